"""Narrow-phase kernels against shapely, closed forms and brute force."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.spatial import ConvexHull, QhullError
from shapely.geometry import Point, Polygon

from granfrac.contact.narrow import (
    FLIP_REL, TIE_REL, collide_discs, collide_polygon_disc, collide_polygons, collide_wall_disc,
    collide_wall_polygon)
from granfrac.geometry.polygon import MAX_VERTICES, bodies_from_shapes, regular_polygon
from granfrac.nscd.integrate import update_rotations, world_vertices

PROPERTY = settings(max_examples=200, deadline=None)


def manifold(kernel, *args):
    """Run a kernel on fresh buffers; returns (gap, normal, point, feature) cut to the count."""
    gap, normal, point = np.full(2, np.nan), np.full(2, np.nan), np.full((2, 2), np.nan)
    feature = np.full(2, -1, dtype=np.int64)
    count = kernel(*args, gap, normal, point, feature)
    return gap[:count], normal, point[:count], feature[:count]


def hull(xy) -> np.ndarray | None:
    """Counter-clockwise convex hull of the points, or None when too thin to be a grain."""
    xy = np.asarray(xy, dtype=float)
    try:
        h = ConvexHull(xy)
    except QhullError:
        return None
    return xy[h.vertices] if h.volume > 0.05 else None


def place(shape: np.ndarray, turn: float, shift) -> np.ndarray:
    c, s = np.cos(turn), np.sin(turn)
    return shape @ np.array([[c, s], [-s, c]]) + np.asarray(shift, dtype=float)


def with_flat_vertex(shape: np.ndarray, k: int, bulge: float) -> np.ndarray:
    """The polygon with a vertex added near the middle of edge k, ``bulge`` outside it: two
    nearly collinear faces."""
    k %= len(shape)
    start, end = shape[k], shape[(k + 1) % len(shape)]
    edge = end - start
    middle = 0.5 * (start + end) + bulge * np.array([edge[1], -edge[0]]) / np.hypot(*edge)
    return np.insert(shape, k + 1, middle, axis=0)


regular = st.builds(regular_polygon, st.integers(3, 12), st.floats(0.3, 1.2),
                    st.floats(0, 2 * np.pi))
shapes = st.one_of(
    regular,
    st.lists(st.tuples(st.floats(-1, 1), st.floats(-1, 1)), min_size=3, max_size=12)
    .map(hull).filter(lambda v: v is not None),
    st.builds(with_flat_vertex, regular, st.integers(0, 11),
              st.sampled_from([1e-12, 1e-10, 1e-8, 1e-6])),
)


@st.composite
def pairs(draw):
    """Two convex polygons, B placed along a random direction at a random offset from the
    position where they just touch: from deep overlap to clearly apart."""
    a = place(draw(shapes), draw(st.floats(0, 2 * np.pi)), (0.0, 0.0))
    b0 = place(draw(shapes), draw(st.floats(0, 2 * np.pi)), (0.0, 0.0))
    theta = draw(st.floats(0, 2 * np.pi))
    u = np.array([np.cos(theta), np.sin(theta)])
    pa = Polygon(a)
    lo, hi = 0.0, 5.0  # B at hi·u is clear of A; bisect to the touching offset
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if pa.intersects(Polygon(b0 + mid * u)) else (lo, mid)
    offset = draw(st.one_of(st.floats(-0.5, 0.5), st.floats(-0.02, 0.02), st.floats(-1e-6, 1e-6)))
    return a, b0 + (hi + offset) * u


def vertex_cone(v: np.ndarray, i: int) -> tuple[np.ndarray, float]:
    """Bisector and half-angle of the normal cone of a counter-clockwise polygon at vertex i."""
    edges = np.roll(v, -1, axis=0) - v
    normals = np.column_stack((edges[:, 1], -edges[:, 0])) / np.hypot(*edges.T)[:, None]
    n_before, n_after = normals[i - 1], normals[i]
    bisector = (n_before + n_after) / np.hypot(*(n_before + n_after))
    return bisector, 0.5 * np.arccos(np.clip(n_before @ n_after, -1.0, 1.0))


@st.composite
def corner_pairs(draw):
    """Two convex polygons whose closest features are a vertex a_i of A and a vertex b_j of B:
    b_j = a_i + δ u with u inside both normal cones. Returns (a, b, i, j, δ)."""
    a = place(draw(shapes), draw(st.floats(0, 2 * np.pi)), (0.0, 0.0))
    b = draw(shapes)
    i = draw(st.integers(0, len(a) - 1))
    j = draw(st.integers(0, len(b) - 1))
    u, half_a = vertex_cone(a, i)
    w, half_b = vertex_cone(b, j)
    assume(min(half_a, half_b) > 0.05)
    turn = np.arctan2(-u[1], -u[0]) - np.arctan2(w[1], w[0])
    turn += draw(st.floats(-0.9, 0.9)) * half_b
    b = place(b, turn, (0.0, 0.0))
    delta = draw(st.floats(1e-6, 0.4))
    return a, b + (a[i] + delta * u - b[j]), i, j, delta


any_pairs = st.one_of(pairs(), corner_pairs().map(lambda c: c[:2]))
alerts = st.floats(0.0, 0.3)


def face_separations(va: np.ndarray, vb: np.ndarray) -> np.ndarray:
    """n_f · (b_j − a_f) minimised over j, for each face f of A (brute force)."""
    edges = np.roll(va, -1, axis=0) - va
    normals = np.column_stack((edges[:, 1], -edges[:, 0])) / np.hypot(*edges.T)[:, None]
    return np.min(np.einsum("fk,fjk->fj", normals, vb[None, :, :] - va[:, None, :]), axis=1)


def penetration_depth(va: np.ndarray, vb: np.ndarray) -> float:
    """Smallest translation that separates A and B: the distance from the origin to the
    boundary of the Minkowski difference A − B."""
    diff = (va[:, None, :] - vb[None, :, :]).reshape(-1, 2)
    h = ConvexHull(diff)
    # Qhull facet equations n·x + c <= 0 inside; the origin's distance to facet k is −c_k.
    return float(np.min(-h.equations[:, 2]))


def reference_ambiguous(va, vb) -> bool:
    """True when A's and B's best faces are within the kernel's tie tolerance (either side may
    then give the reference face, so swapping A and B may change the manifold)."""
    sa, sb = face_separations(va, vb).max(), face_separations(vb, va).max()
    longest = max(np.hypot(*(np.roll(v, -1, axis=0) - v).T).max() for v in (va, vb))
    s = max(sa, sb)
    tol = TIE_REL * longest + FLIP_REL * max(0.0, -s)
    return abs(sb - sa) <= tol + 1e-9


@PROPERTY
@given(any_pairs, alerts)
def test_contact_reported_exactly_within_alert(pair, alert):
    a, b = pair
    distance = Polygon(a).distance(Polygon(b))
    assume(abs(distance - alert) > 1e-9)
    gap, _, _, _ = manifold(collide_polygons, a, b, alert)
    assert (len(gap) > 0) == (distance < alert)
    assert np.all(gap <= alert)


@PROPERTY
@given(any_pairs, alerts)
def test_gaps_agree_with_distance_and_depth(pair, alert):
    a, b = pair
    pa, pb = Polygon(a), Polygon(b)
    gap, _, _, _ = manifold(collide_polygons, a, b, alert)
    assume(len(gap) > 0)
    distance = pa.distance(pb)
    if distance > 0.0:
        assert gap.min() == pytest.approx(distance, abs=1e-9)
        assert np.all(gap >= distance - 1e-9)
    elif pa.intersection(pb).area > 1e-12:
        depth = penetration_depth(a, b)
        assert gap.min() < 0.0
        assert np.all(gap >= -(1 + FLIP_REL) * depth - 1e-9)


@PROPERTY
@given(any_pairs, alerts)
def test_normal_is_unit_and_points_from_a_to_b(pair, alert):
    a, b = pair
    gap, normal, _, _ = manifold(collide_polygons, a, b, alert)
    assume(len(gap) > 0)
    assert np.hypot(*normal) == pytest.approx(1.0, abs=1e-12)
    pa, pb = Polygon(a), Polygon(b)
    inradius = min(p.exterior.distance(p.centroid) for p in (pa, pb))
    if pa.distance(pb) > 0 or penetration_depth(a, b) < 0.5 * inradius:
        toward_b = np.subtract(pb.centroid.coords[0], pa.centroid.coords[0])
        assert toward_b @ normal > 0.0


@PROPERTY
@given(any_pairs, alerts)
def test_swapping_bodies_flips_the_manifold(pair, alert):
    a, b = pair
    assume(not reference_ambiguous(a, b))
    gap, normal, point, feature = manifold(collide_polygons, a, b, alert)
    gap2, normal2, point2, feature2 = manifold(collide_polygons, b, a, alert)
    assert len(gap2) == len(gap)
    if len(gap):
        np.testing.assert_allclose(normal2, -normal, atol=1e-12)
        swapped = (feature % MAX_VERTICES) * MAX_VERTICES + feature // MAX_VERTICES
        order, order2 = np.argsort(swapped), np.argsort(feature2)
        np.testing.assert_array_equal(swapped[order], feature2[order2])
        np.testing.assert_allclose(gap[order], gap2[order2], atol=1e-12)
        np.testing.assert_allclose(point[order], point2[order2], atol=1e-12)


@PROPERTY
@given(any_pairs, alerts)
def test_contact_points_lie_between_the_surfaces(pair, alert):
    a, b = pair
    pa, pb = Polygon(a), Polygon(b)
    gap, _, point, _ = manifold(collide_polygons, a, b, alert)
    for g, p in zip(gap, point):
        for shape in (pa, pb):
            assert shape.distance(Point(p)) <= abs(g) / 2 + 1e-9
    if len(gap) and gap.min() > 0:
        closest = point[np.argmin(gap)]
        for shape in (pa, pb):
            assert shape.distance(Point(closest)) == pytest.approx(gap.min() / 2, abs=1e-9)


@PROPERTY
@given(any_pairs, alerts, st.floats(0, 2 * np.pi))
def test_feature_ids_survive_a_tiny_translation(pair, alert, theta):
    a, b = pair
    pa, pb = Polygon(a), Polygon(b)
    distance = pa.distance(pb)
    assume(abs(distance - alert) > 1e-9)
    assume(distance > 1e-9 or pa.intersection(pb).area > 1e-9)  # not merely touching
    gap, _, _, feature = manifold(collide_polygons, a, b, alert)
    assume(np.all(np.abs(gap - alert) > 1e-9))
    nudge = 1e-12 * np.array([np.cos(theta), np.sin(theta)])
    gap2, _, _, feature2 = manifold(collide_polygons, a, b + nudge, alert)
    assert sorted(feature2.tolist()) == sorted(feature.tolist())
    assert np.all(feature < 4096) and len(set(feature.tolist())) == len(feature)


@PROPERTY
@given(corner_pairs(), alerts)
def test_vertex_on_vertex_gives_one_point_along_their_line(corner, alert):
    a, b, i, j, delta = corner
    assume(abs(delta - alert) > 1e-9)
    gap, normal, point, feature = manifold(collide_polygons, a, b, alert)
    assert len(gap) == (1 if delta < alert else 0)
    if len(gap):
        assert gap[0] == pytest.approx(delta, abs=1e-12)
        np.testing.assert_allclose(normal, (b[j] - a[i]) / delta, atol=1e-9)
        np.testing.assert_allclose(point[0], 0.5 * (a[i] + b[j]), atol=1e-12)
        assert feature[0] == MAX_VERTICES * i + j


def test_squares_side_by_side_touch_face_on_face():
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    for shift, expected in (((1.1, 0.0), 0.1), ((1.1, 0.4), 0.1), ((0.97, -0.25), -0.03)):
        gap, normal, point, feature = manifold(collide_polygons, square, square + shift, 0.2)
        np.testing.assert_allclose(gap, [expected, expected], atol=1e-14)
        np.testing.assert_allclose(normal, (1.0, 0.0), atol=1e-15)
        np.testing.assert_allclose(point[:, 0], 1.0 + expected / 2, atol=1e-14)
        ys = sorted(point[:, 1])
        np.testing.assert_allclose(ys, [max(0, shift[1]), min(1, 1 + shift[1])], atol=1e-14)
        assert len(set(feature.tolist())) == 2
    # Far enough apart and nothing is reported.
    assert len(manifold(collide_polygons, square, square + (1.3, 0.0), 0.2)[0]) == 0


def test_vertex_to_vertex_gives_one_point_along_the_line_of_vertices():
    diamond = regular_polygon(4, 1.0, 0.0)  # tips at (±1, 0), (0, ±1)
    b = diamond + (2.0, 0.0) + 0.25 * np.array([np.cos(0.3), np.sin(0.3)])
    gap, normal, point, feature = manifold(collide_polygons, diamond, b, 0.5)
    tip_b = b[2]
    assert len(gap) == 1
    assert gap[0] == pytest.approx(np.hypot(*(tip_b - (1.0, 0.0))), abs=1e-14)
    np.testing.assert_allclose(normal, (tip_b - (1.0, 0.0)) / gap[0], atol=1e-14)
    np.testing.assert_allclose(point[0], 0.5 * (tip_b + (1.0, 0.0)), atol=1e-14)
    assert feature[0] == 0 * MAX_VERTICES + 2


def test_pentagon_tip_on_a_face_keeps_its_id_when_tilting_either_way():
    base = regular_polygon(4, 2.0, np.pi / 4)  # flat top at y = √2
    ids = []
    for tilt in (0.0, 1e-13, -1e-13, 1e-3, -1e-3):
        tip_down = place(regular_polygon(5, 0.5, -np.pi / 2), tilt, (0.1, np.sqrt(2) + 0.49))
        gap, normal, _, feature = manifold(collide_polygons, base, tip_down, 0.05)
        assert len(gap) == 1
        np.testing.assert_allclose(normal, (0.0, 1.0), atol=1e-12)
        ids.append(int(feature[0]))
    assert len(set(ids[:3])) == 1


def test_favoured_face_that_misses_the_incident_edge_gives_way():
    # A's best face is within FLIP_REL of B's best, so A is favoured, but B's deepest vertex
    # lies past that face's side planes: B's face must give the manifold.
    a = regular_polygon(12, 1.129409732473002, 0.7779429573290192)
    b = np.array([[2.4973750900786977, 0.9488361661033232],
                  [0.5686934735156368, 0.5188273328640612],
                  [0.7992358279098528, 0.08895538926237542],
                  [1.4148063911101199, -0.9530968807104958],
                  [2.7719931437750964, 0.24538210701778862]])
    sa, sb = face_separations(a, b).max(), face_separations(b, a).max()
    assert sa < sb < sa * (1 - FLIP_REL)
    gap, normal, _, _ = manifold(collide_polygons, a, b, 0.05)
    assert len(gap) >= 1
    assert gap.min() == pytest.approx(-penetration_depth(a, b), abs=1e-9)
    normals_b = np.roll(b, -1, axis=0) - b
    best_b = np.argmax(face_separations(b, a))
    np.testing.assert_allclose(-normal, (normals_b[best_b, 1], -normals_b[best_b, 0])
                               / np.hypot(*normals_b[best_b]), atol=1e-12)


def test_nearly_collinear_faces_do_not_hide_a_contact():
    # Vertex 3 lies 2e-11 off the line joining vertices 2 and 0, so faces 2 and 3 tie; B's
    # vertex touches face 3, past face 2's side plane.
    a = np.array([[0.7883886803350965, 0.6151774449047079],
                  [-0.6151774449047079, 0.7883886803350965],
                  [0.0, 0.0],
                  [0.39419434022906596, 0.3075887223735151]])
    b = np.array([[0.43438395435878807, 0.33894856398325834],
                  [1.0159670275080046, 0.0],
                  [1.8043557078431012, 0.6151774449047079]])
    assert Polygon(a).distance(Polygon(b)) < 1e-15
    for lift in (0.0, 0.01):
        edge = a[0] - a[3]
        up = lift * np.array([edge[1], -edge[0]]) / np.hypot(*edge)
        gap, _, _, _ = manifold(collide_polygons, a, b + up, 0.25)
        assert len(gap) >= 1 and gap.min() == pytest.approx(lift, abs=1e-9)
        gap, _, _, _ = manifold(collide_polygon_disc, a, b[0] + 2 * up, lift, 0.25)
        assert gap == pytest.approx([lift], abs=1e-9)


def test_vertex_next_to_a_nearly_collinear_face():
    # B's top is two faces 2e-9 rad apart; A's lowest vertex lies just past their common vertex,
    # above face 3, and the two faces' separations tie: face 2 must give way to face 3.
    eps, delta, h = 1e-9, 1e-3, 0.01
    b = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 0.0], [0.0, eps], [-1.0, 0.0]])
    a = np.array([[-delta, h], [0.3 - delta, h + 0.5], [-0.3 - delta, h + 0.5]])
    distance = Polygon(a).distance(Polygon(b))
    for first, second, sign in ((a, b, 1.0), (b, a, -1.0)):
        gap, normal, _, _ = manifold(collide_polygons, first, second, 0.05)
        assert len(gap) >= 1 and gap.min() == pytest.approx(distance, abs=1e-12)
        np.testing.assert_allclose(sign * normal, (0.0, -1.0), atol=1e-8)


def test_corners_touching_at_one_point():
    # Rounding must not push the touching corner outside both faces' side planes.
    tip = regular_polygon(3, 1.0, 0.0)  # a vertex at (1, 0)
    corner = np.array([[1.0, 0.0], [2.0, 0.0], [2.0, 1.0]])
    for a, b in ((tip, corner), (corner, tip)):
        gap, normal, point, _ = manifold(collide_polygons, a, b, 0.25)
        assert len(gap) == 1
        assert abs(gap[0]) < 1e-15
        np.testing.assert_allclose(point[0], (1.0, 0.0), atol=1e-9)
        assert np.hypot(*normal) == pytest.approx(1.0)


def test_symmetric_corner_overlap_keeps_its_reference_face():
    # Four faces tie exactly: the lower-index face of A must win whatever the rounding.
    diamond = regular_polygon(4, 0.375, 0.0)
    results = set()
    for theta in np.linspace(0, 2 * np.pi, 9):
        nudge = 1e-12 * np.array([np.cos(theta), np.sin(theta)])
        b = diamond + (0.25, 0.0) + nudge
        gap, normal, _, feature = manifold(collide_polygons, diamond, b, 0.1)
        results.add((tuple(np.round(normal, 6)), tuple(sorted(feature.tolist()))))
    assert len(results) == 1


def test_world_vertices_match_bodies():
    shapes = [regular_polygon(5, 0.5, 0.1), 0.4, np.array([[0, 0], [1.0, 0], [0, 2.0]])]
    bodies = bodies_from_shapes(shapes, [[1, 2], [3, 4], [-1, 0.5]], angle=[0.3, 0.0, 2.5])
    q = np.column_stack([bodies.center, bodies.angle])
    rot = np.zeros((bodies.n, 2))
    update_rotations(q, rot, np.full(bodies.n, np.nan))
    out = np.zeros_like(bodies.vertices)
    world_vertices(q, rot, bodies.vertex_offsets, bodies.vertices, bodies.n, out)
    for i in (0, 2):
        lo, hi = bodies.vertex_offsets[i], bodies.vertex_offsets[i + 1]
        np.testing.assert_allclose(out[lo:hi], bodies.world_polygon(i), atol=1e-14)


def test_rotations_follow_every_angle_however_it_was_set():
    """update_rotations computes again only the rows whose angle changed since its last call:
    an angle written from outside between two calls is caught, the others are kept, and a
    zero angle of either sign gives its own sine (-0.0 == 0.0 would hide it)."""
    q = np.zeros((4, 3))
    q[:, 2] = [0.3, 1.0, -0.0, 2.5]
    rot = np.zeros((4, 2))
    angle_of_rot = np.full(4, np.nan)
    update_rotations(q, rot, angle_of_rot)
    q[1, 2] = -0.7  # set from outside, as a checkpoint's restore does
    q[2, 2] = 0.0
    update_rotations(q, rot, angle_of_rot)
    np.testing.assert_array_equal(rot, np.column_stack([np.cos(q[:, 2]), np.sin(q[:, 2])]))
    assert not np.signbit(rot[2, 1])
    np.testing.assert_array_equal(angle_of_rot, q[:, 2])


# ---------------------------------------------------------------- discs and walls


@PROPERTY
@given(shapes, st.floats(0.05, 1.0), st.floats(-2.0, 2.0), st.floats(-2.0, 2.0), alerts)
def test_polygon_disc_against_shapely(shape, radius, x, y, alert):
    center = np.array([x, y])
    polygon = Polygon(shape)
    signed = polygon.distance(Point(center))
    if polygon.contains(Point(center)):
        signed = -polygon.exterior.distance(Point(center))
    expected = signed - radius
    assume(abs(expected - alert) > 1e-9 and abs(signed) > 1e-9)
    gap, normal, point, feature = manifold(collide_polygon_disc, shape, center, radius, alert)
    assert len(gap) == (1 if expected < alert else 0)
    if len(gap):
        assert gap[0] == pytest.approx(expected, abs=1e-9)
        assert np.hypot(*normal) == pytest.approx(1.0, abs=1e-12)
        on_polygon = point[0] - 0.5 * gap[0] * normal
        on_disc = point[0] + 0.5 * gap[0] * normal
        assert polygon.exterior.distance(Point(on_polygon)) < 1e-9
        np.testing.assert_allclose(on_disc, center - radius * normal, atol=1e-9)
        assert feature[0] == 0


def test_disc_centre_inside_a_square_is_pushed_out_through_the_nearest_face():
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    gap, normal, point, _ = manifold(collide_polygon_disc, square, np.array([0.5, 0.9]), 0.2, 0.0)
    np.testing.assert_allclose(gap, [-0.3], atol=1e-15)
    np.testing.assert_allclose(normal, (0.0, 1.0), atol=1e-15)
    np.testing.assert_allclose(point[0], (0.5, 1.0 - 0.15), atol=1e-15)


@PROPERTY
@given(st.floats(0.05, 1.0), st.floats(0.05, 1.0), st.floats(-3.0, 3.0), st.floats(-3.0, 3.0),
       alerts)
def test_discs_against_shapely(ra, rb, x, y, alert):
    ca, cb = np.array([0.2, -0.1]), np.array([x, y])
    distance = np.hypot(*(cb - ca))
    expected = distance - ra - rb
    assume(abs(expected - alert) > 1e-9 and distance > 1e-6)
    gap, normal, point, _ = manifold(collide_discs, ca, ra, cb, rb, alert)
    assert len(gap) == (1 if expected < alert else 0)
    if len(gap):
        assert gap[0] == pytest.approx(expected, abs=1e-12)
        np.testing.assert_allclose(normal, (cb - ca) / distance, atol=1e-12)
        if expected > 0:  # shapely's discs are 1024-gons, inside the true discs by ~5e-6 r
            disc_a, disc_b = Point(ca).buffer(ra, 256), Point(cb).buffer(rb, 256)
            assert disc_a.distance(disc_b) == pytest.approx(expected, abs=1e-5)
        # Midway between the surface points ca + ra n and cb − rb n.
        np.testing.assert_allclose(point[0] - 0.5 * gap[0] * normal, ca + ra * normal, atol=1e-12)
        np.testing.assert_allclose(point[0] + 0.5 * gap[0] * normal, cb - rb * normal, atol=1e-12)


def test_pentagon_flat_on_a_wall_touches_at_two_vertices():
    pentagon = regular_polygon(5, 0.5, -np.pi / 2 + np.pi / 5)  # a flat bottom face
    bottom = pentagon[:, 1].min()
    for height, expected in ((0.02, 0.02), (-0.01, -0.01)):
        b = pentagon + (3.0, height - bottom)
        gap, normal, point, feature = manifold(collide_wall_polygon, np.array([0.0, 0.0]),
                                               np.array([0.0, 1.0]), b, 0.05)
        np.testing.assert_allclose(gap, [expected, expected], atol=1e-14)
        np.testing.assert_allclose(normal, (0.0, 1.0))
        np.testing.assert_allclose(point[:, 1], expected / 2, atol=1e-14)
        assert sorted(feature.tolist()) == sorted(np.argsort(b[:, 1])[:2].tolist())
    b = pentagon + (3.0, 0.06 - bottom)
    assert len(manifold(collide_wall_polygon, np.zeros(2), np.array([0.0, 1.0]), b, 0.05)[0]) == 0


def test_tilted_polygon_on_a_sloping_wall():
    wall_normal = np.array([-np.sin(0.4), np.cos(0.4)])
    wall_point = np.array([1.0, 2.0])
    b = place(regular_polygon(6, 0.7, 0.0), 1.1, (0.5, 3.0))
    distances = (b - wall_point) @ wall_normal
    alert = np.sort(distances)[1] + 1e-6  # both lowest vertices
    gap, normal, point, feature = manifold(collide_wall_polygon, wall_point, wall_normal, b, alert)
    np.testing.assert_allclose(gap, np.sort(distances)[:2], atol=1e-14)
    np.testing.assert_array_equal(feature, np.argsort(distances)[:2])
    np.testing.assert_allclose(point, b[feature] - 0.5 * gap[:, None] * wall_normal, atol=1e-14)
    np.testing.assert_allclose((point - wall_point) @ wall_normal, gap / 2, atol=1e-14)


def test_disc_on_a_wall():
    wall_normal = np.array([1.0, 0.0])  # the left wall
    for x, expected in ((0.8, 0.3), (0.4, -0.1)):
        gap, normal, point, _ = manifold(collide_wall_disc, np.array([0.0, 5.0]), wall_normal,
                                         np.array([x, 1.0]), 0.5, 0.4)
        np.testing.assert_allclose(gap, [expected], atol=1e-15)
        np.testing.assert_allclose(point[0], (expected / 2, 1.0), atol=1e-15)
    assert len(manifold(collide_wall_disc, np.zeros(2), wall_normal, np.array([1.0, 0.0]), 0.5,
                        0.4)[0]) == 0
