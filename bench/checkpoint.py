"""Cost of one load checkpoint (the whole load.h5 rewritten atomically) against the number of
grains and of the snapshots the file holds.

The demo config's packing (400 pentagons, φ = 0.84, made by bench/memory.py) tiled k × k,
bonded and loaded for ``--steps`` steps in this process; then the load stage's write of
load.h5 (series, snapshots, checkpoint, the parent's hash, fsync and rename) timed with 2 and
with 17 snapshots (the paper's test holds 16 interval snapshots and the peak's by its end).

    .venv/bin/python bench/checkpoint.py [--tiles 1 3 4] [--steps 200]
"""

from __future__ import annotations

import argparse
import time

from memory import OUT, base_packing

from granfrac.io.pack import read_pack, write_pack
from granfrac.progress import null_progress
from granfrac.stages import load
from granfrac.stages.labtests import drive_walls
from granfrac.stages.sample import box_size, tiled
from granfrac.state import WALL_TOP


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tiles", type=int, nargs="*", default=[1, 3, 4])
    parser.add_argument("--steps", type=int, default=200)
    args = parser.parse_args()
    stored = read_pack(base_packing())
    print(f"{'N':>6} {'snapshots':>9} {'file MB':>8} {'write s':>8}")
    for k in args.tiles:
        bodies, walls = tiled(stored.bodies, stored.walls, k, k + (k > 2))
        run_dir = OUT / f"checkpoint{bodies.n}"
        run_dir.mkdir(parents=True, exist_ok=True)
        (run_dir / "bonds.h5").unlink(missing_ok=True)
        write_pack(run_dir / "pack.h5", bodies, walls, stored.config_yaml, stored.seed,
                   dict(stored.attrs, n_particles=bodies.n))
        scene = load.load_scene(run_dir, null_progress)
        engine = scene.engine
        drive_walls(engine, scene.config.loading.velocity)
        width, height = box_size(walls)
        test = load.Test(width=width, height=height,
                         top0=float(engine.q[engine.n_bodies + WALL_TOP, 1]))
        for _ in range(args.steps):
            engine.step()
        for held in (2, 17):
            test.snapshots = [load._snapshot(engine, test) for _ in range(held)]
            path = run_dir / "load.h5"
            start = time.perf_counter()
            load._write(path, engine, test, scene.config.to_yaml(), scene.bonded.seed,
                        scene.bonds_path, "running", "", [], scene.lab)
            elapsed = time.perf_counter() - start
            print(f"{bodies.n:>6} {held:>9} {path.stat().st_size / 2**20:>8.1f} "
                  f"{elapsed:>8.3f}", flush=True)


if __name__ == "__main__":
    main()
