"""Time each kernel of one loading step alone, against another checkout's in the same process.

Resumes the last checkpoint of RUN_DIR/load.h5 (as ``granfrac load --resume`` does), takes
``--warmup`` steps, then catches the arguments of the kernels of one more step as the engine
calls them. Each kernel then runs alone on copies of its arguments, ``--repeats`` times, and
with ``--against SRC`` (the ``src`` folder of another checkout, e.g. a ``git worktree`` of the
commit before) in turn with that checkout's kernel of the same name, imported under another
package name so that both live in one process: the machine's drift, which moves whole runs by
tens of percent, then slows both alike. Prints the minimum ms per call of each and whether the
two leave the same bits in every output array. Run it first against an identical copy (a
worktree of this commit): that gives its resolution, kernel by kernel (docs/performance.md).

    .venv/bin/python bench/kernels.py runs/lin20k --against ../before/src [--warmup 20]
                                      [--repeats 7] [--calls 50]

Numba compiles the other checkout's kernels into a temporary folder first (a minute or two).
"""

from __future__ import annotations

import argparse
import importlib
import re
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import granfrac.nscd.engine as engine_module
from sweep import copied, restore, resumed_scene

# The kernels of a step without a narrow phase, as the engine module names them.
KERNELS = ("assemble_contacts", "solve_interactions", "update_positions", "update_rotations",
           "end_contacts")
BOND_KERNELS = ("end_bonds",)
AGAINST = "granfrac_against"


def import_against(src: Path, folder: Path):
    """SRC/granfrac copied into folder as the package AGAINST, its imports renamed; importable."""
    target = folder / AGAINST
    shutil.copytree(src / "granfrac", target, ignore=shutil.ignore_patterns("__pycache__"))
    for path in target.rglob("*.py"):
        text = re.sub(r"\bgranfrac\b", AGAINST, path.read_text())
        path.write_text(text)
    sys.path.insert(0, str(folder))
    return importlib.import_module(AGAINST)


def counterpart(kernel, package: str):
    """The function of the same name and module in the other package."""
    module = kernel.py_func.__module__.replace("granfrac", package, 1)
    return getattr(importlib.import_module(module), kernel.__name__)


def catch_step(engine) -> dict:
    """The arguments of each kernel's first call in one step (copies), by name."""
    caught = {}
    targets = [(engine_module, name) for name in KERNELS]
    targets += [(engine_module.bond_kernels, name) for name in BOND_KERNELS]
    originals = {name: getattr(module, name) for module, name in targets}

    def catcher(name):
        def call(*args):
            caught.setdefault(name, tuple(copied(a) for a in args))
            return originals[name](*args)
        return call

    for module, name in targets:
        setattr(module, name, catcher(name))
    try:
        engine.step()
    finally:
        for module, name in targets:
            setattr(module, name, originals[name])
    return {name: (originals[name], args) for name, args in caught.items()}


def arrays_of(args) -> list[np.ndarray]:
    out = []
    for arg in args:
        if isinstance(arg, np.ndarray):
            out.append(arg)
        elif isinstance(arg, tuple):
            out.extend(field for field in arg if isinstance(field, np.ndarray))
    return out


def changed(args, saved) -> list[int]:
    """Positions of the arguments whose arrays a call changed (those to restore before the
    next): restoring the others too would time a kernel on cold caches."""
    return [k for k, (arg, kept) in enumerate(zip(args, saved))
            if any(not np.array_equal(a, b) for a, b in zip(arrays_of((arg,)), arrays_of((kept,))))]


def mean_time(kernel, work, saved, written: list[int], calls: int) -> float:
    """The mean time of ``calls`` calls of kernel, each on the saved arguments (those at the
    positions ``written`` restored before each call)."""
    work_written = [work[k] for k in written]
    saved_written = [saved[k] for k in written]
    total = 0.0
    for _ in range(calls):
        restore(work_written, saved_written)
        start = time.perf_counter()
        kernel(*work)
        total += time.perf_counter() - start
    return total / calls


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("--against", type=Path, help="the src folder of another checkout")
    parser.add_argument("--warmup", type=int, default=20)
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--calls", type=int, default=50, help="calls timed per repeat")
    args = parser.parse_args()
    engine = resumed_scene(args.run_dir, max(args.warmup, 1)).engine
    with tempfile.TemporaryDirectory() as folder:
        if args.against:
            import_against(args.against.resolve(), Path(folder))
        caught = catch_step(engine)
        print(f"step {engine.step_count}: {engine.n_contacts} contacts, "
              f"{engine.bonds.n} cohesive interactions; ms per call, minimum of "
              f"{args.repeats} repeats of {args.calls} calls")
        for name, (kernel, saved) in caught.items():
            variants = {"this": kernel}
            if args.against:
                variants["against"] = counterpart(kernel, AGAINST)
            work = {tag: tuple(copied(a) for a in saved) for tag in variants}
            for tag, function in variants.items():  # compile, and the outputs to compare
                function(*work[tag])
            written = changed(work["this"], saved)
            same = ""
            if args.against:
                bits = all(np.array_equal(a, b) for a, b in
                           zip(arrays_of(work["this"]), arrays_of(work["against"])))
                same = f"  same bits: {bits}"
            best = {tag: np.inf for tag in variants}
            for repeat in range(args.repeats):
                order = list(variants) if repeat % 2 == 0 else list(variants)[::-1]
                for tag in order:
                    best[tag] = min(best[tag], mean_time(variants[tag], work[tag], saved,
                                                         written, args.calls))
            line = f"  {name:<20} this {1e3 * best['this']:.3f}"
            if args.against:
                change = 100.0 * (best["this"] / best["against"] - 1.0)
                line += f"  against {1e3 * best['against']:.3f} ({change:+.1f}%)"
            print(line + same)


if __name__ == "__main__":
    main()
