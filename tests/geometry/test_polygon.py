"""Polygon and disc mass properties against shapely and closed forms; the Bodies constructors."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import ConvexHull, QhullError
from shapely.geometry import Polygon

from granfrac.errors import GeometryError
from granfrac.geometry.polygon import (
    MAX_VERTICES, bodies_from_discs, bodies_from_polygons, bodies_from_shapes, bounding_radius,
    disc_properties, equivalent_radius, polygon_properties, regular_polygon)
from granfrac.state import DISC, POLYGON

points = st.lists(st.tuples(st.floats(-3.0, 3.0), st.floats(-3.0, 3.0)), min_size=3, max_size=20)


def hull(xy) -> np.ndarray | None:
    """Counter-clockwise convex hull of the points, or None when they are (nearly) collinear."""
    xy = np.asarray(xy, dtype=float)
    try:
        h = ConvexHull(xy)
    except QhullError:
        return None
    return xy[h.vertices] if h.volume > 1e-3 else None


@settings(max_examples=200, deadline=None)
@given(points.map(hull).filter(lambda v: v is not None), st.floats(0.1, 10.0))
def test_area_and_centroid_match_shapely(vertices, density):
    area, centroid, _ = polygon_properties(vertices, density)
    reference = Polygon(vertices)
    scale = np.abs(vertices).max()
    assert area == pytest.approx(reference.area, rel=1e-12)
    np.testing.assert_allclose(centroid, reference.centroid.coords[0], atol=1e-12 * scale)


@settings(max_examples=200, deadline=None)
@given(points.map(hull).filter(lambda v: v is not None), st.floats(-5.0, 5.0),
       st.floats(-5.0, 5.0), st.floats(0.0, 2 * np.pi))
def test_properties_are_invariant_under_rigid_motion(vertices, dx, dy, turn):
    c, s = np.cos(turn), np.sin(turn)
    moved = vertices @ np.array([[c, s], [-s, c]]) + (dx, dy)
    area, centroid, inertia = polygon_properties(vertices)
    area2, centroid2, inertia2 = polygon_properties(moved)
    assert area2 == pytest.approx(area, rel=1e-12)
    assert inertia2 == pytest.approx(inertia, rel=1e-10)
    expected = np.array([c * centroid[0] - s * centroid[1] + dx,
                         s * centroid[0] + c * centroid[1] + dy])
    np.testing.assert_allclose(centroid2, expected, atol=1e-12 * (1 + np.abs(moved).max()))


@pytest.mark.parametrize("n", [3, 4, 5, 6, 12, 64])
def test_regular_polygon_closed_forms(n):
    radius, density = 0.7, 2.5
    vertices = regular_polygon(n, radius, 0.3)
    area, centroid, inertia = polygon_properties(vertices, density)
    assert area == pytest.approx(0.5 * n * radius**2 * np.sin(2 * np.pi / n), rel=1e-13)
    np.testing.assert_allclose(centroid, 0.0, atol=1e-15)
    # Polar moment of a regular n-gon of circumradius R: m R² (1 + 2 cos²(π/n)) / 6.
    mass = density * area
    expected = mass * radius**2 * (1 + 2 * np.cos(np.pi / n) ** 2) / 6
    assert inertia == pytest.approx(expected, rel=1e-13)
    np.testing.assert_allclose(np.hypot(*vertices.T), radius, rtol=1e-15)
    np.testing.assert_allclose(vertices[0], radius * np.array([np.cos(0.3), np.sin(0.3)]))
    assert Polygon(vertices).exterior.is_ccw


def test_rectangle_inertia():
    a, b, density = 3.0, 0.5, 1.7
    rectangle = np.array([[0, 0], [a, 0], [a, b], [0, b]]) + (10.0, -4.0)
    area, centroid, inertia = polygon_properties(rectangle, density)
    mass = density * a * b
    assert area == pytest.approx(a * b, rel=1e-14)
    np.testing.assert_allclose(centroid, (10 + a / 2, -4 + b / 2), rtol=1e-14)
    assert inertia == pytest.approx(mass * (a * a + b * b) / 12, rel=1e-12)


def test_disc_properties():
    area, inertia = disc_properties(0.4, 3.0)
    assert area == pytest.approx(np.pi * 0.16, rel=1e-15)
    assert inertia == pytest.approx(3.0 * area * 0.16 / 2, rel=1e-15)
    assert equivalent_radius(area) == pytest.approx(0.4, rel=1e-15)


def test_clockwise_polygon_is_refused():
    with pytest.raises(GeometryError, match="counter-clockwise"):
        polygon_properties(regular_polygon(5, 1.0)[::-1])


def test_bodies_from_polygons_recentres_and_rotates():
    triangle = np.array([[2.0, 1.0], [4.0, 1.0], [2.0, 4.0]])
    pentagon = regular_polygon(5, 0.5, 0.1)
    center = np.array([[1.0, 2.0], [-3.0, 0.5]])
    bodies = bodies_from_polygons([triangle, pentagon], center, angle=[0.4, -1.0], density=2.0)
    assert bodies.kind.tolist() == [POLYGON, POLYGON]
    assert bodies.vertex_offsets.tolist() == [0, 3, 8]
    np.testing.assert_allclose(bodies.polygon(0), triangle - triangle.mean(axis=0), atol=1e-14)
    for i, shape in enumerate([triangle, pentagon]):
        area, _, inertia = polygon_properties(shape, 2.0)
        assert bodies.mass[i] == pytest.approx(2.0 * area)
        assert bodies.inertia[i] == pytest.approx(inertia)
        assert bodies.radius_eq[i] == pytest.approx(np.sqrt(area / np.pi))
        assert bodies.radius_bound[i] == pytest.approx(bounding_radius(bodies.polygon(i)))
        world = Polygon(bodies.world_polygon(i))
        assert world.area == pytest.approx(area)
        np.testing.assert_allclose(world.centroid.coords[0], center[i], atol=1e-13)
    assert bodies.radius_bound[1] == pytest.approx(0.5)
    assert np.all(bodies.velocity == 0) and np.all(bodies.omega == 0)


def test_bodies_from_discs_and_mixed():
    discs = bodies_from_discs([0.5, 0.25], [[0, 0], [1, 1]], density=4.0)
    assert discs.kind.tolist() == [DISC, DISC]
    assert discs.vertex_offsets.tolist() == [0, 0, 0] and discs.vertices.shape == (0, 2)
    np.testing.assert_allclose(discs.mass, 4.0 * np.pi * np.array([0.25, 0.0625]))
    np.testing.assert_allclose(discs.inertia, discs.mass * np.array([0.25, 0.0625]) / 2)
    np.testing.assert_allclose(discs.radius_eq, [0.5, 0.25])
    mixed = bodies_from_shapes([0.5, regular_polygon(4, 1.0)], [[0, 0], [3, 0]], angle=0.7)
    assert mixed.kind.tolist() == [DISC, POLYGON]
    assert mixed.angle.tolist() == [0.0, 0.7]
    assert mixed.vertex_offsets.tolist() == [0, 0, 4]
    assert mixed.mass[1] == pytest.approx(2.0)


def test_too_many_vertices_are_refused():
    with pytest.raises(GeometryError, match="allowed 3"):
        bodies_from_polygons([regular_polygon(MAX_VERTICES + 1, 1.0)], [[0, 0]])
    with pytest.raises(GeometryError, match="allowed 3"):
        bodies_from_polygons([[[0, 0], [1, 0], [2, 0]]], [[0, 0]])


def test_collinear_and_repeated_vertices_are_dropped():
    square = np.array([[0, 0], [1, 0], [1, 0], [1, 0.5 + 1e-14], [1, 1], [0.5, 1], [0, 1]])
    bodies = bodies_from_polygons([square], [[0, 0]])
    np.testing.assert_allclose(bodies.polygon(0) + 0.5, [[0, 0], [1, 0], [1, 1], [0, 1]],
                               atol=1e-13)
    kept = np.array([[0, 0], [1, 0], [1.0 + 1e-9, 0.5], [1, 1], [0, 1]])  # bulges by 1e-9
    assert bodies_from_polygons([kept], [[0, 0]]).vertex_offsets[-1] == 5


def test_non_convex_or_clockwise_polygons_are_refused():
    dart = np.array([[0, 0], [2, 1], [0, 2], [0.5, 1]])
    for shape in (dart, regular_polygon(5, 1.0)[::-1]):
        with pytest.raises(GeometryError, match="not convex"):
            bodies_from_polygons([shape], [[0, 0]])
