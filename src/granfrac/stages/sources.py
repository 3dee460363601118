"""Packings that the pack stage builds without deposit and compaction (``pack.run``):

- ``voronoi_packing``: the cells of a seeded Voronoi tessellation of the final box
  (geometry.shapes), offset inwards by half a gap g. The cells tile the box, so the solid
  fraction is φ(g) = Σ A_k(g) / ((W − g)(H − g)), the walls moved onto the offset faces;
  φ(0) = 1 and φ falls with g, so g is found by bisection to give
  ``compaction.target_solid_fraction`` (or ``particles.voronoi_gap`` is taken as it is).
  Every face against a wall is flat by construction: no smoothing.
- ``lattice_packing``: equal regular polygons (or discs) of circumradius ½ on a triangular
  lattice of spacing 1 + ``packing.gap``, in rows across a box of ``box.aspect_ratio``, walls
  on the grains' extremes; then the smoothing of the generated packings (for polygons).
- ``file_packing``: the polygons of ``packing.file`` (io.polygons), checked (``check_grains``),
  in the file's box or their bounding box; then the smoothing of the generated packings.

Each returns (bodies, walls, stats) in its own length unit; ``pack.run`` rescales.
"""

from __future__ import annotations

import numpy as np
import shapely
from shapely.geometry.polygon import orient

from granfrac.config import Config
from granfrac.errors import InputFileError
from granfrac.geometry.polygon import (MAX_VERTICES, bodies_from_shapes, polygon_properties,
                                       regular_polygon)
from granfrac.geometry.shapes import offset_cells, voronoi_cells
from granfrac.io.hdf5 import file_sha256
from granfrac.io.polygons import PolygonFile, read_polygons
from granfrac.rng import stage_rng
from granfrac.stages.sample import n_vertices, smooth_at_walls
from granfrac.state import Bodies, Walls, box_walls

# Bisection on the Voronoi gap: steps, and the widest gap tried (in mean cell diameters).
GAP_STEPS = 60
GAP_MAX = 0.5
# A polygon of the file is convex when its hull is larger by at most this share of its area.
CONVEX_TOL = 1e-9
# A grain may stick out of the file's box by this share of the box's size (round-off).
BOX_TOL = 1e-9


def voronoi_packing(config: Config) -> tuple[Bodies, Walls, dict]:
    """The Voronoi packing of ``config`` (module docstring), in units of the cells' mean
    equivalent diameter before the offset (the box holds n cells of area π/4 on average)."""
    p = config.particles
    width = np.sqrt(p.n * np.pi / 4.0 / config.box.aspect_ratio)
    height = config.box.aspect_ratio * width
    seeds = stage_rng(config.seed, "pack", "voronoi").uniform((0.0, 0.0), (width, height),
                                                                (p.n, 2))
    cells = voronoi_cells(seeds, width, height, p.voronoi_lloyd)
    gap = p.voronoi_gap
    if gap is None:
        gap = _gap_for(cells, width, height, config.compaction.target_solid_fraction)
    kept = [cell for cell in offset_cells(cells, gap) if cell is not None]
    centroids = np.array([polygon_properties(cell)[1] for cell in kept])
    bodies = bodies_from_shapes(kept, centroids, 0.0, p.density)
    walls = box_walls(0.5 * gap, width - 0.5 * gap, 0.5 * gap, height - 0.5 * gap)
    return bodies, walls, dict(voronoi_gap=gap, n_dropped=len(cells) - len(kept),
                               voronoi_lloyd=p.voronoi_lloyd)


def _offset_fraction(cells: list, width: float, height: float, gap: float) -> float:
    """φ(g) of the module docstring."""
    area = sum(polygon_properties(c)[0] for c in offset_cells(cells, gap) if c is not None)
    return area / ((width - gap) * (height - gap))


def _gap_for(cells: list, width: float, height: float, target: float) -> float:
    """The gap g in [0, GAP_MAX] with φ(g) = target, by bisection (φ falls as g grows)."""
    lo, hi = 0.0, GAP_MAX
    if _offset_fraction(cells, width, height, hi) > target:
        return hi
    for _ in range(GAP_STEPS):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _offset_fraction(cells, width, height, mid) > target else (lo, mid)
    return 0.5 * (lo + hi)


def lattice_packing(config: Config) -> tuple[Bodies, Walls, dict]:
    """The lattice packing of ``config`` (module docstring): n grains in rows of m, the rows
    a √3/2 apart and every other one shifted by a/2, m = round(sqrt(n √3 / (2α))) so that the
    rows' height over their width is near the aspect ratio α."""
    p = config.particles
    n = p.n
    spacing = 1.0 + config.packing.gap
    per_row = max(1, int(round(np.sqrt(n * np.sqrt(3.0) / (2.0 * config.box.aspect_ratio)))))
    k = np.arange(n)
    row, col = k // per_row, k % per_row
    center = np.column_stack([(col + 0.5 * (row % 2)) * spacing,
                              row * spacing * np.sqrt(3.0) / 2.0])
    sides = n_vertices(p)
    if sides == 0:
        shapes = [0.5] * n
        extent = np.column_stack([center - 0.5, center + 0.5])
    else:
        angle = (stage_rng(config.seed, "pack", "orientation").uniform(0.0, 2.0 * np.pi / sides,
                                                                       n)
                 if p.orientation == "random" else np.full(n, float(p.orientation)))
        shapes = [regular_polygon(sides, 0.5, a) for a in angle]
        extent = np.array([[*(c + s.min(axis=0)), *(c + s.max(axis=0))]
                           for c, s in zip(center, shapes)])
    bodies = bodies_from_shapes(shapes, center, 0.0, p.density)
    walls = box_walls(extent[:, 0].min(), extent[:, 2].max(), extent[:, 1].min(),
                      extent[:, 3].max())
    smoothing = {}
    if sides:  # a disc has no face to flatten
        bodies, walls, smoothing = smooth_at_walls(bodies, walls, config.smoothing)
    return bodies, walls, dict(lattice_gap=config.packing.gap, lattice_per_row=per_row,
                               **smoothing)


def file_packing(config: Config) -> tuple[Bodies, Walls, dict]:
    """The packing of ``packing.file`` (module docstring), in the file's unit."""
    packing = config.packing
    read = read_polygons(packing.file)
    grains = check_grains(read, packing.convex_hull, packing.overlap_tolerance)
    box = read.box or _bounding_box(grains)
    _check_inside(read, grains, box)
    centroids = np.array([polygon_properties(g)[1] for g in grains])
    bodies = bodies_from_shapes(grains, centroids, 0.0, config.particles.density)
    walls = box_walls(box[0], box[2], box[1], box[3])
    length_scale = float(np.mean(2.0 * bodies.radius_eq))
    bodies, walls, smoothing = smooth_at_walls(bodies, walls, config.smoothing)
    return bodies, walls, dict(packing_file=str(packing.file),
                               packing_file_sha256=file_sha256(packing.file),
                               length_unit=packing.length_unit, length_scale=length_scale,
                               box_from_file=read.box is not None, **smoothing)


def check_grains(read: PolygonFile, hull: bool, overlap_tolerance: float) -> list[np.ndarray]:
    """The grains of a packing file as counter-clockwise (n, 2) vertex arrays, or an
    InputFileError naming the file and the first grain that is not a simple convex polygon
    (a non-convex one is replaced by its convex hull if ``hull``), or two grains that overlap
    by more than ``overlap_tolerance`` of the smaller one's area; fewer than 3 grains are
    refused."""
    path = read.path
    if not read.polygons:
        raise InputFileError(f"{path}: the packing file holds no grain")
    if len(read.polygons) < 3:
        raise InputFileError(f"{path}: {len(read.polygons)} grains, a packing needs at least 3")
    grains = []
    for name, geometry in zip(read.names, read.polygons):
        grains.append(_grain(geometry, hull, f"{path}: grain {name}"))
    polygons = np.array([shapely.Polygon(g) for g in grains], dtype=object)
    area = shapely.area(polygons)
    left, right = shapely.STRtree(polygons).query(polygons, predicate="intersects")
    for a, b in zip(left, right):
        if a < b:
            shared = shapely.intersection(polygons[a], polygons[b]).area
            if shared > overlap_tolerance * min(area[a], area[b]):
                raise InputFileError(
                    f"{path}: grains {read.names[a]} and {read.names[b]} overlap by "
                    f"{shared / min(area[a], area[b]):.3g} of the smaller one's area, more than "
                    f"packing.overlap_tolerance = {overlap_tolerance:g}")
    return grains


def _grain(geometry, hull: bool, where: str) -> np.ndarray:
    """One grain checked (check_grains), as counter-clockwise vertices without the repeat."""
    if geometry.geom_type != "Polygon" or geometry.is_empty:
        raise InputFileError(f"{where}: a {geometry.geom_type}, expected a polygon")
    if len(geometry.interiors):
        raise InputFileError(f"{where}: a polygon with a hole; grains are convex")
    if not geometry.is_valid:
        raise InputFileError(f"{where}: self-intersecting ({shapely.is_valid_reason(geometry)})")
    if geometry.area <= 0.0:
        raise InputFileError(f"{where}: a polygon without area")
    convex = geometry.convex_hull
    if convex.area - geometry.area > CONVEX_TOL * geometry.area:
        if not hull:
            raise InputFileError(
                f"{where}: not convex (its convex hull is {convex.area / geometry.area - 1:.3g} "
                f"larger); set packing.convex_hull: true to replace it by its hull")
        geometry = convex
    ring = np.asarray(orient(geometry, 1.0).exterior.coords, dtype=np.float64)[:-1]
    if len(ring) > MAX_VERTICES:
        raise InputFileError(f"{where}: {len(ring)} vertices, at most {MAX_VERTICES} allowed")
    return ring


def _bounding_box(grains: list[np.ndarray]) -> tuple[float, float, float, float]:
    points = np.concatenate(grains)
    return (*points.min(axis=0), *points.max(axis=0))


def _check_inside(read: PolygonFile, grains: list[np.ndarray], box) -> None:
    """InputFileError naming the first grain that sticks out of the file's box."""
    size = max(box[2] - box[0], box[3] - box[1])
    low = np.array(box[:2]) - BOX_TOL * size
    high = np.array(box[2:]) + BOX_TOL * size
    for name, grain in zip(read.names, grains):
        if np.any(grain < low) or np.any(grain > high):
            raise InputFileError(f"{read.path}: grain {name} lies partly outside the box "
                                 f"{tuple(float(v) for v in box)}")
