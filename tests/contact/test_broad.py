"""The broad phase's Verlet list against a brute-force O(N²) search (jax-md's neighbour-list test).

A list built with reach ``alert + margin`` must hold exactly the pairs whose bounding circles are
within that reach (a grain and an active wall: the grain's circle within reach of the wall line);
and as long as ``stale`` says it is still valid, it must hold every pair within ``alert`` of the
current positions. The grains (discs and polygons of mixed sizes) and the walls random-walk with
steps from far below to far above the margin.
"""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from granfrac.contact.broad import OVERFLOW, BroadPhase, detect_pairs
from granfrac.geometry.polygon import bodies_from_shapes, regular_polygon
from granfrac.nscd.engine import Engine, StepParameters
from granfrac.state import Walls, box_walls


def mixed_grains(rng, n_bodies, size):
    """Discs and regular 3- to 7-gons of bounding radii 0.1 to 0.9 in a size × size square."""
    shapes = []
    for _ in range(n_bodies):
        radius = rng.uniform(0.1, 0.9)
        if rng.random() < 0.4:
            shapes.append(radius)
        else:
            shapes.append(regular_polygon(int(rng.integers(3, 8)), radius, rng.uniform(0, 2)))
    return bodies_from_shapes(shapes, rng.uniform(0.0, size, (n_bodies, 2)),
                              rng.uniform(0.0, 2 * np.pi, n_bodies))


def walls_around(size):
    """The box's four walls, a slanted fifth one across a corner, and a removed sixth one."""
    box = box_walls(-0.5, size + 0.5, -0.5, size + 0.5)
    slant = np.array([1.0, 1.0]) / np.sqrt(2.0)
    return Walls(point=np.vstack([box.point, [[0.2 * size, 0.2 * size], [0.5 * size, 0.0]]]),
                 normal=np.vstack([box.normal, [slant, [0.0, 1.0]]]),
                 velocity=np.zeros((6, 2)), active=np.array([True] * 5 + [False]))


def scene_rows(bodies, walls):
    """The engine's coordinates: grains, then walls (a point of the line), as (n_rows, 3)."""
    q = np.zeros((bodies.n + walls.n, 3))
    q[: bodies.n, :2] = bodies.center
    q[: bodies.n, 2] = bodies.angle
    q[bodies.n :, :2] = walls.point
    return q


def brute_force_keys(q, radius_bound, wall_normal, wall_active, reach):
    """Keys i * n_rows + j of every pair within ``reach`` (the kernel's test, over all pairs)."""
    n_bodies = radius_bound.shape[0]
    n_rows = q.shape[0]
    i, j = np.triu_indices(n_bodies, k=1)
    dx = q[j, 0] - q[i, 0]
    dy = q[j, 1] - q[i, 1]
    reach_ij = radius_bound[i] + radius_bound[j] + reach
    near = dx * dx + dy * dy < reach_ij * reach_ij
    keys = set((i[near] * n_rows + j[near]).tolist())
    for w in np.flatnonzero(wall_active):
        row = n_bodies + w
        dist = ((q[:n_bodies, 0] - q[row, 0]) * wall_normal[w, 0]
                + (q[:n_bodies, 1] - q[row, 1]) * wall_normal[w, 1])
        keys |= set((row * n_rows + np.flatnonzero(dist < radius_bound + reach)).tolist())
    return keys


def listed_keys(broad, n_rows):
    """The list's keys, after checking that they are sorted, unique and match (pair_i, pair_j)."""
    n = broad.n_pairs
    key, i, j = broad.pair_key[:n], broad.pair_i[:n], broad.pair_j[:n]
    assert np.all(np.diff(key) > 0)
    np.testing.assert_array_equal(key, i * n_rows + j)
    grain_pair = i < broad.n_bodies
    assert np.all(i[grain_pair] < j[grain_pair])
    assert np.all(j < broad.n_bodies)
    return set(key.tolist())


def closest_unlisted(q, radius_bound, wall_normal, wall_active, listed):
    """The grain pair and the wall–grain pair not in the list whose bounding circles are the
    nearest (None where there is none): ((i, j), (row, b))."""
    n_bodies = radius_bound.shape[0]
    n_rows = q.shape[0]
    i, j = np.triu_indices(n_bodies, k=1)
    excess = (np.hypot(q[j, 0] - q[i, 0], q[j, 1] - q[i, 1]) - radius_bound[i] - radius_bound[j])
    unlisted = ~np.isin(i * n_rows + j, list(listed))
    grains = None
    if unlisted.any():
        k = np.flatnonzero(unlisted)[np.argmin(excess[unlisted])]
        grains = (i[k], j[k])
    row, b = np.meshgrid(n_bodies + np.flatnonzero(wall_active), np.arange(n_bodies),
                         indexing="ij")
    row, b = row.ravel(), b.ravel()
    w = row - n_bodies
    excess = ((q[b, 0] - q[row, 0]) * wall_normal[w, 0] + (q[b, 1] - q[row, 1]) * wall_normal[w, 1]
              - radius_bound[b])
    unlisted = ~np.isin(row * n_rows + b, list(listed)) & (excess > 0.0)
    wall = None
    if unlisted.any():
        k = np.flatnonzero(unlisted)[np.argmin(excess[unlisted])]
        wall = (row[k], b[k])
    return grains, wall


def random_walk(seed, n_bodies, alert, margin, n_moves):
    """Move grains and walls; check the list after each move.

    A move is either a diffusion of the grains and walls by random steps (0.002 to 3 margins),
    or a pinch: the nearest pair outside the list (two grains, or a wall and a grain) closes in by
    0.3 to 2 margins, head on, the worst case for the list. Returns (rebuilds, moves checked while
    the list was valid)."""
    rng = np.random.default_rng(seed)
    size = 1.5 * np.sqrt(n_bodies)
    bodies = mixed_grains(rng, n_bodies, size)
    walls = walls_around(size)
    q = scene_rows(bodies, walls)
    n_rows = q.shape[0]
    radius = bodies.radius_bound
    broad = BroadPhase(n_bodies, n_rows, alert, margin)
    checked = 0
    for _ in range(n_moves):
        if broad.stale(q, walls.normal):
            broad.rebuild(q, radius, walls.normal, walls.active)
            listed = listed_keys(broad, n_rows)
            assert listed == brute_force_keys(q, radius, walls.normal, walls.active,
                                              alert + margin)
            assert not broad.stale(q, walls.normal)
        else:
            listed = listed_keys(broad, n_rows)
            near = brute_force_keys(q, radius, walls.normal, walls.active, alert)
            assert not near - listed, f"pairs within alert not in a valid list: {near - listed}"
            checked += 1
        if rng.random() < 0.5:
            pinch(rng, q, radius, walls, listed, margin)
        else:
            scale = margin * 10.0 ** rng.uniform(-2.7, 0.5)
            moving = rng.random(n_bodies) < rng.uniform(0.05, 1.0)
            q[:n_bodies, :2] += moving[:, None] * rng.normal(0.0, scale, (n_bodies, 2))
            q[:n_bodies, 2] += rng.normal(0.0, 1.0, n_bodies)
            # Walls slide along and across their lines, towards the grains or away from them.
            q[n_bodies:, :2] += rng.normal(0.0, 0.5 * scale, (walls.n, 2))
    return broad.n_rebuilds, checked


def pinch(rng, q, radius_bound, walls, listed, margin):
    """Close the nearest unlisted grain pair (each grain half the way) or wall–grain pair."""
    grains, wall = closest_unlisted(q, radius_bound, walls.normal, walls.active, listed)
    closing = rng.uniform(0.3, 2.0) * margin
    if grains is not None and (wall is None or rng.random() < 0.5):
        i, j = grains
        e = (q[j, :2] - q[i, :2]) / np.linalg.norm(q[j, :2] - q[i, :2])
        q[i, :2] += 0.5 * closing * e
        q[j, :2] -= 0.5 * closing * e
    elif wall is not None:
        row = wall[0]
        q[row, :2] += closing * walls.normal[row - radius_bound.shape[0]]


def test_the_list_holds_every_pair_within_alert_along_a_random_walk():
    rebuilds, checked = random_walk(seed=7, n_bodies=60, alert=0.05, margin=0.25, n_moves=400)
    # Both branches ran many times: the walk takes small steps (the list survives) and large ones.
    assert rebuilds > 40 and checked > 40


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n_bodies=st.integers(1, 40),
       alert=st.floats(0.0, 0.2), margin=st.floats(0.01, 1.0))
def test_the_list_is_sound_for_any_scene(seed, n_bodies, alert, margin):
    random_walk(seed, n_bodies, alert, margin, n_moves=40)


def built_list(seed, n_bodies, size, margin):
    """A scene of mixed grains and walls and its freshly built list (alert 0.05)."""
    rng = np.random.default_rng(seed)
    bodies = mixed_grains(rng, n_bodies, size)
    walls = walls_around(size)
    q = scene_rows(bodies, walls)
    broad = BroadPhase(bodies.n, q.shape[0], 0.05, margin)
    broad.rebuild(q, bodies.radius_bound, walls.normal, walls.active)
    return rng, walls, q, broad


def test_small_moves_keep_the_list():
    """Grains and walls that move less than a quarter margin in all never call for a rebuild."""
    margin = 0.2
    rng, walls, q, broad = built_list(3, 30, 8.0, margin)
    q0 = q.copy()
    for _ in range(20):
        angle = rng.uniform(0.0, 2 * np.pi, q.shape[0])
        length = rng.uniform(0.0, 0.24 * margin, q.shape[0])
        q[:, 0] = q0[:, 0] + length * np.cos(angle)
        q[:, 1] = q0[:, 1] + length * np.sin(angle)
        assert not broad.stale(q, walls.normal)
    broad.invalidate()
    assert broad.stale(q, walls.normal)


def test_a_wall_closing_in_calls_for_a_rebuild_and_one_backing_off_does_not():
    """Grains at rest: a wall that moves towards them by more than the margin makes the list
    stale; walls that move away, however far, cannot bring any pair within alert."""
    margin = 0.2
    _, walls, q, broad = built_list(4, 20, 6.0, margin)
    n_bodies = broad.n_bodies
    q[n_bodies:, :2] -= 10.0 * margin * walls.normal
    assert not broad.stale(q, walls.normal)
    top = n_bodies + 1
    q[top, :2] = broad.q_ref[top, :2] + 1.01 * margin * walls.normal[1]
    assert broad.stale(q, walls.normal)


def test_too_small_buffers_overflow_and_the_list_grows_until_it_fits():
    """A crowded cluster: far more pairs than the initial capacity (8 per grain)."""
    rng = np.random.default_rng(5)
    n_bodies = 60
    bodies = bodies_from_shapes(list(rng.uniform(0.3, 0.5, n_bodies)),
                                rng.uniform(0.0, 1.5, (n_bodies, 2)))
    walls = walls_around(1.5)
    q = scene_rows(bodies, walls)
    n_rows = q.shape[0]
    reach = 0.3
    expected = brute_force_keys(q, bodies.radius_bound, walls.normal, walls.active, reach)

    # The kernel: a buffer one pair short overflows, one of exactly the count does not.
    args = (q, bodies.radius_bound, n_bodies, walls.normal, walls.active, reach,
            np.empty(4 * n_bodies, np.int64), np.empty(n_bodies, np.int64))
    for capacity, result in ((len(expected) - 1, OVERFLOW), (len(expected), len(expected))):
        pairs = [np.empty(capacity, np.int64) for _ in range(3)]
        assert detect_pairs(*args, *pairs) == result

    # The wrapper: the same list, after growing its buffers and retrying as often as needed.
    broad = BroadPhase(n_bodies, n_rows, reach, 0.0)
    capacity0 = broad.pair_i.shape[0]
    assert len(expected) > 2 * capacity0  # at least two growths
    broad.rebuild(q, bodies.radius_bound, walls.normal, walls.active)
    assert broad.pair_i.shape[0] >= len(expected)
    assert listed_keys(broad, n_rows) == expected
    assert broad.n_rebuilds == 1


@pytest.mark.parametrize("n_bodies", [0, 1])
def test_a_scene_of_no_or_one_grain(n_bodies):
    """No grain, no pair; one grain only has walls for neighbours."""
    rng = np.random.default_rng(6)
    bodies = mixed_grains(rng, n_bodies, 1.0)
    walls = walls_around(1.0)
    q = scene_rows(bodies, walls)
    broad = BroadPhase(n_bodies, q.shape[0], 0.05, 5.0)
    broad.rebuild(q, bodies.radius_bound, walls.normal, walls.active)
    expected = brute_force_keys(q, bodies.radius_bound, walls.normal, walls.active, 5.05)
    assert listed_keys(broad, q.shape[0]) == expected
    assert len(expected) == 5 * n_bodies  # the active walls are within 5 of a grain in the box


def test_the_engine_grows_its_contact_buffers_with_the_list():
    """Crowded discs: the engine's first detection grows the list and the contact buffers, and
    finds every disc pair and wall–disc pair within alert, with its gap (closed form)."""
    rng = np.random.default_rng(8)
    n_bodies = 60
    radius = rng.uniform(0.3, 0.5, n_bodies)
    centre = rng.uniform(0.0, 1.5, (n_bodies, 2))
    walls = box_walls(-0.2, 1.7, -0.2, 1.7)
    engine = Engine(bodies_from_shapes(list(radius), centre), walls, StepParameters())
    capacity0 = engine.broad.pair_i.shape[0]
    n_contacts = engine.detect()
    assert engine.broad.pair_i.shape[0] > capacity0
    i, j = np.triu_indices(n_bodies, k=1)
    gaps = np.hypot(*(centre[j] - centre[i]).T) - radius[i] - radius[j]
    wall_gaps = np.einsum("wbk,wk->wb", centre[None] - walls.point[:, None], walls.normal) - radius
    expected = np.sort(np.concatenate([gaps, wall_gaps.ravel()]))
    expected = expected[expected <= engine.params.alert]
    assert n_contacts == expected.size > capacity0
    np.testing.assert_allclose(np.sort(engine.contacts.gap[:n_contacts]), expected, rtol=0,
                               atol=1e-12)
