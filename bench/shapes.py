"""The figure of docs/model.md's "Grain shapes": one small packing of each shape family.

Packs, through the pack stage, about 150 grains each of pentagons, irregular polygons (the keys
of configs/demo_irregular.yaml), Voronoi cells, a triangular lattice of hexagons with a gap, and
the file packing of configs/demo_file.yaml, all at their config's φ, and draws them side by
side with their φ and the pack stage's shape keys. About three minutes on one core.

    .venv/bin/python bench/shapes.py [--out docs/shapes.png]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from matplotlib.collections import LineCollection, PolyCollection
from matplotlib.figure import Figure

from granfrac.config import Config, load_config
from granfrac.io.pack import read_pack
from granfrac.progress import null_progress
from granfrac.report.outlines import grain_outlines, split_outlines
from granfrac.stages import pack
from granfrac.state import WALL_BOTTOM, WALL_LEFT, WALL_RIGHT, WALL_TOP

ROOT = Path(__file__).resolve().parents[1]
N = 150

CASES = {
    "pentagon": ("regular pentagons\n(shape: pentagon)", dict(particles=dict(n=N))),
    "irregular": ("irregular: 5–8 vertices,\nelongation 1–1.5, angularity 0.5",
                  dict(particles=dict(n=N, shape="irregular", orientation="random"))),
    "voronoi": ("voronoi: 2 Lloyd steps,\ngap solved for φ", dict(particles=dict(
        n=N, shape="voronoi"))),
    "lattice": ("lattice of hexagons,\ngap 0.05 d (packing.source: lattice)", dict(
        particles=dict(n=N, shape="polygon", n_vertices=6, orientation=0.5236),
        packing=dict(source="lattice", gap=0.05))),
}


def configs() -> dict[str, tuple[str, Config]]:
    chosen = {name: (label, Config(name=name, seed=2016, **keys))
              for name, (label, keys) in CASES.items()}
    chosen["file"] = ("from a file: 240 grains\nof a WKT slice in mm",
                      load_config(ROOT / "configs" / "demo_file.yaml"))
    return chosen


def draw(panels: list[tuple[str, object]], path: Path) -> Path:
    fig = Figure(figsize=(3.2 * len(panels), 4.6), layout="compressed")
    for ax, (label, stored) in zip(fig.subplots(1, len(panels)), panels):
        b, w = stored.bodies, stored.walls
        vertices, offsets = grain_outlines(b, b.center, b.angle)
        ax.add_collection(PolyCollection(split_outlines(vertices, offsets), facecolors="0.75",
                                         edgecolors="0.25", linewidths=0.4))
        x0, x1 = w.point[WALL_LEFT, 0], w.point[WALL_RIGHT, 0]
        y0, y1 = w.point[WALL_BOTTOM, 1], w.point[WALL_TOP, 1]
        ax.add_collection(LineCollection([[(x0, y0), (x1, y0)], [(x0, y1), (x1, y1)]],
                                         colors="k", linewidths=2.0))
        ax.autoscale_view()
        ax.set_aspect("equal")
        ax.set_axis_off()
        ax.set_title(f"{label}\nφ = {stored.attrs['solid_fraction']:.3f}, "
                     f"{stored.attrs['n_particles']} grains", fontsize="medium")
    fig.savefig(path, dpi=110)
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "shapes.png")
    args = parser.parse_args()
    work = ROOT / "bench" / "out" / "shapes"
    panels = []
    for name, (label, config) in configs().items():
        path = pack.run(config, work / name, null_progress)
        panels.append((label, read_pack(path)))
        print(f"{name}: φ = {panels[-1][1].attrs['solid_fraction']:.4f}")
    print(draw(panels, args.out))


if __name__ == "__main__":
    main()
