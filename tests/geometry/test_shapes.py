"""Every shape family gives convex, counter-clockwise grains with their centroid at the body
origin, whose areas and moments of inertia agree with shapely (areas) and with a shapely
triangulation (inertias); the irregular and Voronoi constructions keep their promises."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from shapely.geometry import Polygon

from granfrac.config import Config
from granfrac.geometry.shapes import irregular_polygons, offset_cells, voronoi_cells
from granfrac.io.polygons import read_polygons
from granfrac.stages.sample import discs_to_polygons, grain_shapes
from granfrac.stages.sources import file_packing, lattice_packing, voronoi_packing
from granfrac.geometry.polygon import bodies_from_discs
from granfrac.state import POLYGON


def triangulated_inertia(vertices: np.ndarray, density: float) -> float:
    """Polar moment about the origin from shapely's triangles: a triangle (a, b, c) has
    J_O = A/6 (a·a + b·b + c·c + a·b + b·c + c·a)."""
    total = 0.0
    for triangle in shapely.delaunay_triangles(Polygon(vertices)).geoms:
        a, b, c = np.asarray(triangle.exterior.coords)[:3]
        area = triangle.area
        total += area / 6.0 * (a @ a + b @ b + c @ c + a @ b + b @ c + c @ a)
    return density * total


def generated(shape: str, **keys):
    """Grains of the pack pipeline's substitution, placed in discs on a row (no deposit)."""
    config = Config(particles=dict(shape=shape, orientation="random", **keys))
    rng = np.random.default_rng(5)
    radius = rng.uniform(0.25, 0.75, 60)
    discs = bodies_from_discs(radius, np.column_stack([np.arange(60) * 2.0, np.zeros(60)]))
    shapes, angle = grain_shapes(radius, config.particles, rng)
    return discs_to_polygons(discs, shapes, angle, config.particles), radius, discs


def families(tmp_path):
    square_row = "\n".join(
        f"POLYGON (({x} 0, {x + 1} 0, {x + 1} 1, {x} 1, {x} 0))" for x in (0, 2, 4, 6))
    (tmp_path / "row.wkt").write_text(square_row)
    yield "pentagon", generated("pentagon")[0]
    yield "polygon", generated("polygon", n_vertices=7)[0]
    yield "irregular", generated("irregular")[0]
    yield "voronoi", voronoi_packing(Config(particles=dict(n=80, shape="voronoi")))[0]
    yield "lattice", lattice_packing(Config(particles=dict(n=40), packing=dict(
        source="lattice", gap=0.05), smoothing=dict(depth=0.0)))[0]
    yield "file", file_packing(Config(packing=dict(source="file", file=str(tmp_path / "row.wkt")),
                                      smoothing=dict(depth=0.0)))[0]


def test_every_family_gives_convex_ccw_grains_centred_with_shapely_mass_properties(tmp_path):
    for name, bodies in families(tmp_path):
        assert bodies.n > 3 and np.all(bodies.kind == POLYGON), name
        density = bodies.mass / (np.pi * bodies.radius_eq**2)
        for i in range(bodies.n):
            local = bodies.polygon(i)
            reference = Polygon(local)
            assert reference.is_valid and reference.exterior.is_ccw, (name, i)
            assert reference.convex_hull.area == pytest.approx(reference.area, rel=1e-12)
            edge = np.roll(local, -1, axis=0) - local
            before = np.roll(edge, 1, axis=0)
            turn = before[:, 0] * edge[:, 1] - before[:, 1] * edge[:, 0]
            assert np.all(turn > 0), (name, i)
            scale = bodies.radius_bound[i]
            np.testing.assert_allclose(reference.centroid.coords[0], 0.0, atol=1e-12 * scale)
            assert np.pi * bodies.radius_eq[i] ** 2 == pytest.approx(reference.area, rel=1e-12)
            assert bodies.inertia[i] == pytest.approx(
                triangulated_inertia(local, density[i]), rel=1e-10), (name, i)


def test_irregular_grains_lie_in_their_discs_and_follow_the_keys():
    bodies, radius, discs = generated("irregular", n_vertices_min=4, n_vertices_max=9,
                                      elongation_min=1.2, elongation_max=2.0, angularity=0.8)
    counts = np.diff(bodies.vertex_offsets)
    assert counts.min() >= 4 and counts.max() <= 9 and len(set(counts)) > 3
    elongations = []
    for i in range(bodies.n):
        # In the disc's frame turned by the grain's angle, the vertices lie on the ellipse
        # x² + (λ y)² = R², inside the disc.
        c, s = np.cos(bodies.angle[i]), np.sin(bodies.angle[i])
        x, y = ((bodies.world_polygon(i) - discs.center[i]) @ np.array([[c, -s], [s, c]])).T
        assert np.all(np.hypot(x, y) <= radius[i] * (1 + 1e-12))
        steep = np.abs(y) > 0.2 * radius[i]
        ratio = np.sqrt((radius[i] ** 2 - x[steep] ** 2) / y[steep] ** 2)
        np.testing.assert_allclose(ratio, ratio[0], rtol=1e-9)
        elongations.append(ratio[0])
    assert 1.2 - 1e-9 <= min(elongations) and max(elongations) <= 2.0 + 1e-9
    assert np.ptp(elongations) > 0.5  # drawn over the range


def test_regular_case_of_the_irregular_construction_is_the_regular_polygon():
    config = Config(particles=dict(shape="irregular", n_vertices_min=6, n_vertices_max=6,
                                   elongation_min=1.0, elongation_max=1.0, angularity=0.0))
    polygon = irregular_polygons(np.array([0.5]), config.particles, np.random.default_rng(1))[0]
    area = Polygon(polygon).area
    assert area == pytest.approx(0.5 * 6 * 0.25 * np.sin(2 * np.pi / 6), rel=1e-12)


def test_voronoi_cells_tile_the_box_and_the_offset_leaves_the_gap():
    rng = np.random.default_rng(3)
    width, height = 8.0, 6.0
    cells = voronoi_cells(rng.uniform((0, 0), (width, height), (60, 2)), width, height, lloyd=1)
    union = shapely.union_all([Polygon(c) for c in cells])
    assert union.area == pytest.approx(width * height, rel=1e-9)
    assert sum(Polygon(c).area for c in cells) == pytest.approx(width * height, rel=1e-9)
    gap = 0.1
    shrunk = [Polygon(c) for c in offset_cells(cells, gap)]
    tree = shapely.STRtree(shrunk)
    for k, cell in enumerate(shrunk):
        near = [m for m in tree.query(cell.buffer(2 * gap)) if m != k]
        assert min(cell.distance(shrunk[m]) for m in near) == pytest.approx(gap, rel=1e-6)


def test_a_file_row_of_squares_reads_as_four_unit_squares(tmp_path):
    path = tmp_path / "row.wkt"
    path.write_text("# bbox: 0 0 8 1\n" + "\n".join(
        f"POLYGON (({x} 0, {x + 1} 0, {x + 1} 1, {x} 1, {x} 0))" for x in (0, 2, 4, 6)))
    read = read_polygons(path)
    assert read.box == (0.0, 0.0, 8.0, 1.0)
    assert [p.area for p in read.polygons] == [1.0] * 4
