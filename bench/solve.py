"""Time the solver on the steps of a loaded sample with several local levels, interleaved.

Loads the bonded sample of RUN_DIR, resumes its last checkpoint (as ``granfrac load --resume``
does), takes ``--warmup`` steps, then ``--steps`` more; at each of these it catches the problem
the solver gets and solves it from the same start with every ``--levels`` value of
``solver.local_level`` in turn (forward, then backward), before the step goes on with the
config's own. The solves of one step are milliseconds apart, so a machine whose speed drifts
slows them alike. Prints, per level, ms per solve, sweeps (full and local) and interaction
updates in full sweeps' worth per step.

    .venv/bin/python bench/solve.py runs/bench_paper --warmup 100 --steps 800 [--levels 0,3]
                                    [--set solver.tol=2e-6]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import granfrac.nscd.engine as engine_module
from granfrac.nscd.blocks import N_GROUPS
from sweep import by_name, copied, restore, resumed_scene


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("--warmup", type=int, default=100,
                        help="untimed steps first (at least one: it compiles the solver)")
    parser.add_argument("--steps", type=int, default=800)
    parser.add_argument("--levels", default="0,3", help="local levels, comma-separated")
    parser.add_argument("--set", dest="overrides", action="append", default=[],
                        metavar="KEY=VALUE", help="a load-stage key, as `granfrac load --set`")
    args = parser.parse_args()
    levels = [float(level) for level in args.levels.split(",")]
    engine = resumed_scene(args.run_dir, max(args.warmup, 1), args.overrides).engine
    solve = engine_module.solve_interactions
    totals = {level: [0.0, 0, 0] for level in levels}  # seconds, sweeps, updates
    interactions = []

    def solve_each_way(*problem):
        saved = [copied(a) for a in problem]
        named = by_name(problem)
        interactions.append(named["n_contacts"] + named["bonds"].start[N_GROUPS])
        for level in levels + levels[::-1]:
            restore(problem, saved)
            variant = by_name(problem) | dict(local_level=level)
            start = time.perf_counter()
            sweeps, _change, updates = solve(*variant.values())
            total = totals[level]
            total[0] += time.perf_counter() - start
            total[1] += sweeps
            total[2] += updates
        restore(problem, saved)
        return solve(*problem)

    engine_module.solve_interactions = solve_each_way
    for _ in range(args.steps):
        engine.step()
    engine_module.solve_interactions = solve
    solves = 2 * args.steps
    mean_interactions = sum(interactions) / len(interactions)
    print(f"{args.steps} steps from step {engine.step_count - args.steps}, "
          f"{mean_interactions:.0f} interactions, tol {engine.params.tol:g}")
    for level, (seconds, sweeps, updates) in totals.items():
        print(f"local_level {level:g}: {1e3 * seconds / solves:.3f} ms per solve, "
              f"{sweeps / solves:.2f} sweeps, {updates / solves / mean_interactions:.2f} "
              f"sweeps' worth of interaction updates")


if __name__ == "__main__":
    main()
