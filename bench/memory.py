"""Peak memory and time per step of the pack and load stages against the number of grains, and
the estimate of granfrac.resources beside them.

load: the demo config's packing (400 pentagons at φ = 0.84, made once) tiled to larger
samples, each bonded and loaded for about ``--steps`` steps by a ``granfrac load`` subprocess
on one thread. pack: ``granfrac pack configs/demo.yaml`` at each size, cut short after
``--steps`` deposit and compaction steps (``deposit.max_steps``, ``compaction.max_steps``: the
run then fails on purpose, once every array of the compaction has been allocated). Prints, per
size: grains, peak resident memory (the kernel's rusage of the child), the estimate, their
ratio, and ms per step (load: wall time of the loop / steps, the start of a test).

    .venv/bin/python bench/memory.py [--tiles 1 2 4 8 14] [--pack-sizes 400 1600 6400 25600]
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from granfrac import resources
from granfrac.config import load_config
from granfrac.io.load import read_load
from granfrac.io.pack import read_pack, write_pack
from granfrac.progress import null_progress
from granfrac.stages import pack
from granfrac.stages.sample import box_size, tiled

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "bench" / "out" / "memory"
DEMO = ROOT / "configs" / "demo.yaml"
GRANFRAC = [sys.executable, "-m", "granfrac"]
ENV = dict(os.environ, NUMBA_NUM_THREADS="1")


def base_packing() -> Path:
    path = OUT / "demo400" / "pack.h5"
    if not path.exists():
        pack.run(load_config(DEMO), path.parent, null_progress)
    return path


def measure_load(base: Path, n_x: int, n_y: int, steps: int) -> dict:
    stored = read_pack(base)
    bodies, walls = tiled(stored.bodies, stored.walls, n_x, n_y)
    run_dir = OUT / f"load{bodies.n}"
    run_dir.mkdir(parents=True, exist_ok=True)
    for name in ("bonds.h5", "load.h5"):
        (run_dir / name).unlink(missing_ok=True)
    write_pack(run_dir / "pack.h5", bodies, walls, stored.config_yaml, stored.seed,
               dict(stored.attrs, n_particles=bodies.n))
    base_config = load_config(DEMO)
    height = box_size(walls)[1]
    strain = steps * base_config.loading.velocity * base_config.time.dt / height
    config = load_config(DEMO, [f"loading.max_strain={strain:.6g}"])
    code, peak = resources.peak_memory(
        [*GRANFRAC, "load", str(run_dir), "--set", f"loading.max_strain={strain:.6g}"],
        env=ENV, log=run_dir / "log.txt")
    if code != 0:
        raise SystemExit(f"load of {bodies.n} grains failed (exit {code}): {run_dir}/log.txt")
    attrs = read_load(run_dir / "load.h5").attrs
    estimate = resources.estimate_load(config, bodies.n, height)
    return dict(n=bodies.n, peak=peak, estimate=estimate.memory,
                ms=1e3 * attrs["wall_time_s"] / attrs["steps"], est_ms=estimate.ms_per_step)


def measure_pack(n: int, steps: int) -> dict:
    run_dir = OUT / f"pack{n}"
    _, peak = resources.peak_memory(
        [*GRANFRAC, "pack", str(DEMO), "--out", str(run_dir), "--set", f"particles.n={n}",
         "--set", f"deposit.max_steps={steps}", "--set", f"compaction.max_steps={steps}"],
        env=ENV, log=OUT / f"pack{n}.txt")
    config = load_config(DEMO, [f"particles.n={n}"])
    estimate = resources.estimate_pack(config)
    return dict(n=n, peak=peak, estimate=estimate.memory, ms=float("nan"),
                est_ms=estimate.ms_per_step)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tiles", type=int, nargs="*", default=[1, 2, 4, 8, 14],
                        help="k: the demo packing tiled k × k")
    parser.add_argument("--pack-sizes", type=int, nargs="*", default=[400, 1600, 6400, 25600])
    parser.add_argument("--steps", type=int, default=100)
    args = parser.parse_args()
    OUT.mkdir(parents=True, exist_ok=True)
    print(f"{'stage':>5} {'N':>7} {'peak MB':>8} {'estimate MB':>11} {'ratio':>6} "
          f"{'ms/step':>8} {'est ms':>7}")
    base = base_packing() if args.tiles else None
    for stage, measure in ([("load", lambda k=k: measure_load(base, k, k, args.steps))
                            for k in args.tiles]
                           + [("pack", lambda n=n: measure_pack(n, args.steps))
                              for n in args.pack_sizes]):
        r = measure()
        print(f"{stage:>5} {r['n']:>7} {r['peak'] / resources.MB:>8.0f} "
              f"{r['estimate'] / resources.MB:>11.0f} {r['estimate'] / r['peak']:>6.2f} "
              f"{r['ms']:>8.2f} {r['est_ms']:>7.2f}", flush=True)

if __name__ == "__main__":
    main()
