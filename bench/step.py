"""Time one NSCD step of a settled pile of pentagons, for N = 1000, 5000 and 20 000 grains.

The pile is made once by the pack stage at 1000 grains (phases 1–5, no smoothing needed),
then tiled side by side and on top of itself to 5000 and 20 000 grains inside a box of four
walls, and settled under gravity for a few hundred steps before the timed steps. Prints, per N:
ms per step, its detection and solver shares, NLGS sweeps per step, interactions and ns per
interaction update (solver time / (sweeps × interactions)).

    .venv/bin/python bench/step.py [--steps 200] [--settle 300] [--sizes 1000 5000 20000]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import granfrac.nscd.engine as engine_module
from granfrac.config import Config
from granfrac.nscd.engine import Engine, StepParameters
from granfrac.progress import null_progress
from granfrac.stages import pack
from granfrac.stages.sample import tiled
from timing import timed_kernels

CACHE = Path(__file__).resolve().parent / "out" / "pile1000" / "pack.h5"


def base_pile() -> "pack.Bodies":
    if not CACHE.exists():
        config = Config.model_validate({"name": "pile1000", "particles": {"n": 1000}})
        pack.run(config, CACHE.parent, null_progress)
    from granfrac.io.pack import read_pack
    return read_pack(CACHE)


def measure(bodies, walls, steps: int, settle: int) -> dict:
    params = StepParameters(dt=0.1, gravity=(0.0, -1e-3), tol=1e-4, max_iter=1000)
    engine = Engine(bodies, walls, params)
    for _ in range(settle):  # settle the tiles onto each other
        engine.step()
    sweeps = 0
    updates = 0
    with timed_kernels(engine_module, ("solve_interactions", "detect_contacts")) as timers:
        start = time.perf_counter()
        for _ in range(steps):
            stats = engine.step()
            sweeps += stats.iterations
            updates += stats.iterations * stats.n_contacts
    total = time.perf_counter() - start
    solve = timers["solve_interactions"].total
    return dict(n=bodies.n, ms_step=1e3 * total / steps,
                ms_detect=1e3 * timers["detect_contacts"].total / steps,
                ms_solve=1e3 * solve / steps, sweeps=sweeps / steps, contacts=stats.n_contacts,
                ns_update=1e9 * solve / max(updates, 1), rebuilds=engine.broad.n_rebuilds)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--settle", type=int, default=300, help="untimed steps first")
    parser.add_argument("--sizes", type=int, nargs="+", default=[1000, 5000, 20000])
    args = parser.parse_args()
    stored = base_pile()
    tiles = {1000: (1, 1), 5000: (5, 1), 20000: (10, 2)}
    print(f"{'N':>6} {'ms/step':>8} {'detect':>7} {'solve':>7} {'sweeps':>7} {'contacts':>9} "
          f"{'ns/update':>9} {'rebuilds':>8}")
    for n in args.sizes:
        bodies, walls = tiled(stored.bodies, stored.walls, *tiles[n])
        r = measure(bodies, walls, args.steps, args.settle)
        print(f"{r['n']:>6} {r['ms_step']:>8.2f} {r['ms_detect']:>7.2f} {r['ms_solve']:>7.2f} "
              f"{r['sweeps']:>7.1f} {r['contacts']:>9} {r['ns_update']:>9.1f} {r['rebuilds']:>8}")


if __name__ == "__main__":
    main()
