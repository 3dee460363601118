"""Loads that differ from a run's in rounding only: the spread of a single run's peak.

Two perturbations of the paper's benchmark, whose figures docs/accuracy.md gives ("A change of
rounding alone"):

- ``ulp RUN_DIR NEW_DIR [--ulps K]``: NEW_DIR gets RUN_DIR's pack.h5 with every grain centre
  moved by K units in the last place, up and right (np.nextafter, K times); then bond and load
  it as any run. The bond network is the same; its rest lengths move by about 1e-14 d.
- ``fma -- GRANFRAC_ARGS``: runs ``granfrac GRANFRAC_ARGS`` with every kernel compiled with
  fused multiply–adds (Numba ``fastmath={"contract"}``: each a·b + c rounded once). Its kernels
  go to a cache of their own (NUMBA_CACHE_DIR, set here if unset), apart from the engine's.

    .venv/bin/python bench/rounding.py ulp runs/paper runs/paper_ulp1
    granfrac bond runs/paper_ulp1 && granfrac load runs/paper_ulp1
    mkdir runs/paper_fma && cp runs/paper/pack.h5 runs/paper/bonds.h5 runs/paper_fma/
    .venv/bin/python bench/rounding.py fma -- load runs/paper_fma
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
from pathlib import Path

import h5py
import numpy as np


def perturbed_pack(run_dir: Path, new_dir: Path, ulps: int) -> Path:
    """NEW_DIR/pack.h5: RUN_DIR's with every grain centre K ulps up and right."""
    new_dir.mkdir(parents=True)
    target = new_dir / "pack.h5"
    shutil.copy(run_dir / "pack.h5", target)
    with h5py.File(target, "a") as h5:
        center = h5["bodies/center"][()]
        for _ in range(ulps):
            center = np.nextafter(center, np.inf)
        h5["bodies/center"][...] = center
    return target


def run_with_fused_multiply_adds(granfrac_args: list[str]) -> None:
    """``granfrac granfrac_args`` with numba.njit compiling every kernel with FMA contraction,
    cached apart: Numba's cache keys a kernel on its signature and source, not its flags, so
    in the project's cache these kernels would take the place of the engine's."""
    # Before numba is imported: its config reads the variable then, and a kernel's cache
    # folder is chosen when the kernel is declared, before any compilation reloads it.
    if "numba" in sys.modules:
        raise SystemExit("numba was imported before the FMA cache folder could be set")
    os.environ["NUMBA_CACHE_DIR"] = str(Path(tempfile.gettempdir()) / "granfrac-fma")
    import numba

    plain = numba.njit

    def fused(*args, **kwargs):
        kwargs["fastmath"] = {"contract"}
        if len(args) == 1 and callable(args[0]):  # used as @njit
            return plain(**kwargs)(args[0])
        return plain(*args, **kwargs)

    numba.njit = fused  # before granfrac.jit imports it
    from granfrac.cli import main as granfrac_main

    sys.argv = ["granfrac", *granfrac_args]
    granfrac_main()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    ulp = commands.add_parser("ulp", help="a pack.h5 with every grain centre moved by K ulps")
    ulp.add_argument("run_dir", type=Path)
    ulp.add_argument("new_dir", type=Path)
    ulp.add_argument("--ulps", type=int, default=1)
    fma = commands.add_parser("fma", help="granfrac with fused multiply-adds in every kernel")
    fma.add_argument("granfrac_args", nargs=argparse.REMAINDER)
    args = parser.parse_args()
    if args.command == "ulp":
        if args.new_dir.exists():
            parser.error(f"{args.new_dir} exists: give a new folder")
        print(perturbed_pack(args.run_dir, args.new_dir, args.ulps))
    else:
        run_with_fused_multiply_adds([a for a in args.granfrac_args if a != "--"])


if __name__ == "__main__":
    main()
