"""Grain shapes beyond the regular polygons: random convex polygons and Voronoi cells (numpy,
scipy.spatial, shapely).

- ``irregular_polygons``: for a disc of radius R, n vertices (uniform in a range) at polar
  angles θ_k = 2π (k + a (U_k − ½)) / n, U_k uniform in [0, 1), a the angularity, on the circle
  of radius R; then the y axis is shortened by the elongation λ (uniform in a range). Points of
  a circle taken in angular order are in convex position, and the affine shortening keeps
  convexity, so every grain is convex and lies in its disc; λ = 1, a = 0 is the regular n-gon.
  The grain's orientation is its body angle.
- ``voronoi_cells``: the cells of the Voronoi tessellation of seeds in a rectangle, clipped to
  it exactly by mirroring the seeds across its four sides (the mirrored cells' shared faces are
  the sides), after ``lloyd`` Lloyd iterations (each seed moved to its cell's centroid), which
  make the cells rounder and of more even size.
- ``offset_cells``: each cell's faces moved inwards by half a gap g (shapely's mitred negative
  buffer), so that two cells that shared a face are g apart along it. The inward offset of a
  convex polygon is convex.
"""

from __future__ import annotations

import numpy as np
import shapely
from scipy.spatial import Voronoi

from granfrac.geometry.polygon import polygon_properties


def irregular_polygon(radius: float, n_vertices: int, elongation: float, angularity: float,
                      jitter: np.ndarray) -> np.ndarray:
    """(n, 2) counter-clockwise vertices of one irregular grain, in the frame of its disc's
    centre (module docstring); ``jitter`` (n,) the U_k in [0, 1)."""
    k = np.arange(n_vertices)
    theta = 2.0 * np.pi * (k + angularity * (jitter - 0.5)) / n_vertices
    return radius * np.column_stack([np.cos(theta), np.sin(theta) / elongation])


def irregular_polygons(radius: np.ndarray, particles,
                       rng: np.random.Generator) -> list[np.ndarray]:
    """One irregular grain inscribed in each disc of ``radius`` (N,); ``particles`` gives the
    ranges of vertex counts and elongations and the angularity."""
    n = radius.size
    counts = rng.integers(particles.n_vertices_min, particles.n_vertices_max + 1, n)
    elongation = rng.uniform(particles.elongation_min, particles.elongation_max, n)
    jitter = rng.uniform(0.0, 1.0, (n, particles.n_vertices_max))
    return [irregular_polygon(float(radius[i]), int(counts[i]), float(elongation[i]),
                              particles.angularity, jitter[i, :counts[i]])
            for i in range(n)]


def voronoi_cells(seeds: np.ndarray, width: float, height: float,
                  lloyd: int = 0) -> list[np.ndarray]:
    """The Voronoi cells of ``seeds`` (N, 2) in the box [0, width] × [0, height], clipped to it,
    as counter-clockwise (n_k, 2) vertex arrays in seed order, after ``lloyd`` Lloyd steps."""
    points = np.asarray(seeds, dtype=np.float64)
    for _ in range(lloyd + 1):
        cells = _clipped_cells(points, width, height)
        points = np.array([polygon_properties(cell)[1] for cell in cells])
    return cells


def _clipped_cells(seeds: np.ndarray, width: float, height: float) -> list[np.ndarray]:
    n = len(seeds)
    x, y = seeds.T
    mirrored = np.concatenate([seeds, np.column_stack([-x, y]),
                               np.column_stack([2.0 * width - x, y]),
                               np.column_stack([x, -y]), np.column_stack([x, 2.0 * height - y])])
    diagram = Voronoi(mirrored)
    cells = []
    for k in range(n):
        vertices = diagram.vertices[diagram.regions[diagram.point_region[k]]]
        # Round-off puts vertices of the sides a hair outside the box: put them on it.
        vertices = np.clip(vertices, (0.0, 0.0), (width, height))
        hull = shapely.convex_hull(shapely.MultiPoint(vertices))
        cells.append(_ring(shapely.geometry.polygon.orient(hull, 1.0)))
    return cells


def offset_cells(cells: list[np.ndarray], gap: float) -> list[np.ndarray | None]:
    """Each cell with its faces moved inwards by ``gap / 2``, counter-clockwise; None for a
    cell that this leaves without area."""
    if gap == 0.0:
        return [np.array(cell) for cell in cells]
    polygons = np.array([shapely.Polygon(cell) for cell in cells], dtype=object)
    shrunk = shapely.buffer(polygons, -0.5 * gap, join_style="mitre", mitre_limit=1e6)
    return [None if p.is_empty or p.area <= 0.0 or p.geom_type != "Polygon"
            else _ring(shapely.geometry.polygon.orient(p, 1.0)) for p in shrunk]


def _ring(polygon) -> np.ndarray:
    """The (n, 2) exterior vertices of a shapely polygon, without the closing repeat."""
    return np.asarray(polygon.exterior.coords, dtype=np.float64)[:-1]
