"""Cost of a loading step against the number of grains: a packed sample tiled n_x × n_y times.

Takes the pack.h5 of a run (default: the paper's sample, ``granfrac pack configs/paper.yaml
--out runs/paper``), writes tiled copies of it (bench/out/tiled_N/pack.h5: the blocks side by
side and on top of each other in one box), then times each with ``bench/load.py`` in a process
of its own (bond stage, the start of the compression test, kernel shares) and reads that
process's peak resident memory (``resources.peak_memory``: measured by a small launcher, not by
this script, whose own memory a forked child would count).

    .venv/bin/python bench/scale.py [RUN_DIR] [--tiles 1x1 2x2 5x4] [--steps 100] [--warmup 100]
                                    [--set KEY=VALUE ...]

``--set solver.max_iter=3`` caps the sweeps at the linear branch's count (2.8 a step on the
paper's sample): the cost of such a step at each size, which the start of the test (70 sweeps
a step) would otherwise hide; a measure of cost, not a physics run.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

from granfrac import resources
from granfrac.geometry.polygon import bodies_from_shapes
from granfrac.io.pack import read_pack, write_pack
from granfrac.state import box_walls

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent


def tile(source: Path, n_x: int, n_y: int, out: Path) -> int:
    """Write ``out/pack.h5``: the packing of ``source`` repeated n_x × n_y times; return N."""
    stored = read_pack(source / "pack.h5")
    b, walls = stored.bodies, stored.walls
    width = walls.point[3, 0] - walls.point[2, 0]
    height = walls.point[1, 1] - walls.point[0, 1]
    origin = np.array([walls.point[2, 0], walls.point[0, 1]])
    shifts = [np.array([ix * width, iy * height]) - origin
              for iy in range(n_y) for ix in range(n_x)]
    shapes = [b.polygon(i) for i in range(b.n)] * len(shifts)
    centres = np.vstack([b.center + shift for shift in shifts])
    angles = np.tile(b.angle, len(shifts))
    density = float(b.mass[0] / (np.pi * b.radius_eq[0] ** 2))
    bodies = bodies_from_shapes(shapes, centres, angles, density)
    out.mkdir(parents=True, exist_ok=True)
    (out / "bonds.h5").unlink(missing_ok=True)
    write_pack(out / "pack.h5", bodies, box_walls(0.0, n_x * width, 0.0, n_y * height),
               stored.config_yaml, stored.seed, dict(stored.attrs, n_particles=bodies.n))
    return bodies.n


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path, nargs="?", default=ROOT / "runs" / "paper")
    parser.add_argument("--tiles", nargs="+", default=["1x1", "2x2", "5x4"])
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--warmup", type=int, default=100)
    parser.add_argument("--set", dest="overrides", action="append", default=[],
                        metavar="KEY=VALUE", help="passed on to bench/load.py")
    args = parser.parse_args()
    for spec in args.tiles:
        n_x, n_y = (int(k) for k in spec.split("x"))
        out = HERE / "out" / f"tiled_{spec}"
        n = tile(args.run_dir, n_x, n_y, out)
        with tempfile.TemporaryDirectory() as folder:
            log = Path(folder) / "load.log"
            code, peak = resources.peak_memory(
                [sys.executable, str(HERE / "load.py"), str(out), "--steps", str(args.steps),
                 "--warmup", str(args.warmup),
                 *(f"--set={item}" for item in args.overrides)], log=log)
            print(f"== {spec}: {n} grains; peak resident memory {peak / 2**30:.2f} GiB"
                  f" (exit {code})")
            print(log.read_text().strip())


if __name__ == "__main__":
    main()
