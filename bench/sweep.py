"""Time the Gauss–Seidel sweeps alone on one step's problem of a loaded sample.

Loads the bonded sample of RUN_DIR and resumes its last checkpoint (as ``granfrac load
--resume`` does), takes ``--warmup`` steps, catches the problem the solver gets at the next step,
then solves it ``--repeat`` times from the same start with exactly ``--sweeps`` full sweeps (tol
0, no local sweeps) and prints the best time per sweep and per interaction update. Only
``load_scene``, ``resume_state``, ``drive_walls`` and ``nscd.engine.solve_interactions`` are
used, so the same script times an older engine of the same solver signature
(``PYTHONPATH=<worktree>/src``; the local sweeps' round changed it).

    .venv/bin/python bench/sweep.py runs/paper [--sweeps 40] [--repeat 7] [--warmup 30]
"""

from __future__ import annotations

import argparse
import inspect
import time
from pathlib import Path

import numpy as np

import granfrac.nscd.engine as engine_module
import granfrac.nscd.solver as solver
from granfrac.progress import null_progress
from granfrac.stages.labtests import drive_walls
from granfrac.stages.load import Test, load_scene, resume_state


def resumed_scene(run_dir: Path, warmup: int, overrides=()):
    """The load scene of run_dir resumed from the last checkpoint of its load.h5 (as ``granfrac
    load --resume`` does), its walls driven, after ``warmup`` more steps."""
    scene = load_scene(run_dir, null_progress, overrides)
    engine = scene.engine
    resume_state(run_dir / "load.h5", engine, Test(width=0.0, height=0.0, top0=0.0),
                 scene.config.loading.snapshot_every)
    drive_walls(engine, scene.config.loading.velocity)
    for _ in range(warmup):
        engine.step()
    return scene


def caught_problem(run_dir: Path, warmup: int) -> tuple:
    """The arguments of the solver at the step after ``warmup`` steps from the checkpoint, with
    copies of every array they hold."""
    engine = resumed_scene(run_dir, warmup).engine
    solve = engine_module.solve_interactions
    caught = {}

    def catch(*args):
        caught["args"] = args
        caught["copies"] = [copied(a) for a in args]
        return solve(*args)

    engine_module.solve_interactions = catch
    engine.step()
    engine_module.solve_interactions = solve
    return caught["args"], caught["copies"]


def by_name(problem: tuple) -> dict:
    """The solver's arguments of a caught problem by parameter name (``solve_interactions``'s
    signature), so that a script changes one of them without counting positions."""
    names = inspect.signature(solver.solve_interactions.py_func).parameters
    return dict(zip(names, problem))


def copied(value):
    """A copy of a solver argument: an array, an interaction record of arrays, or a scalar."""
    if isinstance(value, np.ndarray):
        return value.copy()
    if isinstance(value, tuple):  # an interaction record
        return type(value)(*(np.copy(field) for field in value))
    return value


def restore(args, copies) -> None:
    """Write the copies back into the solver's arguments, in place."""
    for arg, saved in zip(args, copies):
        if isinstance(arg, np.ndarray):
            arg[...] = saved
        elif isinstance(arg, tuple):
            for field, kept in zip(arg, saved):
                field[...] = kept


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("--sweeps", type=int, default=40)
    parser.add_argument("--repeat", type=int, default=7)
    parser.add_argument("--warmup", type=int, default=30)
    args = parser.parse_args()
    problem, copies = caught_problem(args.run_dir, args.warmup)
    arguments = by_name(problem) | dict(tol=0.0, max_iter=args.sweeps, local_level=0.0)
    best = np.inf
    for _ in range(args.repeat):
        restore(problem, copies)
        start = time.perf_counter()
        engine_module.solve_interactions(*arguments.values())
        best = min(best, time.perf_counter() - start)
    n_contacts, bonds = arguments["n_contacts"], arguments["bonds"]
    n = n_contacts + bonds.i.shape[0]
    per_sweep = best / args.sweeps
    print(f"{n_contacts} contacts, {bonds.i.shape[0]} cohesive interactions: "
          f"{1e3 * per_sweep:.3f} ms per sweep, {1e9 * per_sweep / n:.1f} ns per interaction "
          f"update (best of {args.repeat})")


if __name__ == "__main__":
    main()
