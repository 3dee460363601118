"""Kept contacts' kinematics (contact.persist): the small turns of a grain pair's normal, and the
pairs' own motion that decides which pairs a partial narrow phase collides."""

import math

import numpy as np
from numba import njit

from granfrac.contact.persist import TINY_TURN, mark_pairs, remember_positions, turn_cos_sin


@njit
def _turns(angles):
    out = np.empty((angles.shape[0], 2))
    for k in range(angles.shape[0]):
        out[k, 0], out[k, 1] = turn_cos_sin(angles[k])
    return out


def test_small_turns_have_the_librarys_cosine_and_sine_to_the_bit():
    """Below TINY_TURN the cosine rounds to 1 and the sine to the angle (under half an ulp
    from the exact values): the library's own results, without its calls; above, its calls."""
    rng = np.random.default_rng(5)
    angles = np.concatenate([rng.uniform(-TINY_TURN, TINY_TURN, 100_000),
                             rng.uniform(-1e-6, 1e-6, 100_000), rng.uniform(-3.0, 3.0, 1000),
                             [0.0, -0.0, 5e-324, np.nextafter(TINY_TURN, 0.0), TINY_TURN,
                              -TINY_TURN, 2.0 * TINY_TURN]])
    got = _turns(angles)
    expected = np.array([(math.cos(a), math.sin(a)) for a in angles])
    np.testing.assert_array_equal(got, expected)
    assert np.array_equal(np.signbit(got[:, 1]), np.signbit(expected[:, 1]))  # -0.0 kept
    assert math.cos(2.0 * TINY_TURN) < 1.0  # twice the bound would be wrong


def test_a_pass_remembers_the_coordinates_of_the_rows_it_collided_and_says_if_it_was_full():
    rng = np.random.default_rng(3)
    q, q_narrow = rng.random((7, 3)), rng.random((7, 3))
    marked = rng.random(7) < 0.5
    expected = np.where(marked[:, None], q, q_narrow)
    assert not remember_positions(q, q_narrow, marked)
    np.testing.assert_array_equal(q_narrow, expected)
    assert remember_positions(q, q_narrow, np.ones(7, dtype=np.bool_))
    np.testing.assert_array_equal(q_narrow, q)


def _rotation(angle):
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]])


def test_a_pairs_motion_bounds_the_change_of_every_vector_between_its_bodies_points():
    """The measure of mark_pairs, |Δ(x_j − x_i)| + |Δθ_i| r_i + |Δθ_j| r_j, is at least the
    change of Q − P for any point P of i and Q of j within their bounding radii (so of their
    gap), over random moves; and a move that both bodies share gives 0."""
    rng = np.random.default_rng(11)
    radius = np.array([0.7, 0.4])
    pair_i, pair_j = np.array([0]), np.array([1])
    for _ in range(300):
        q0 = np.column_stack([rng.uniform(-1, 1, (2, 2)), rng.uniform(-3, 3, 2)])
        q1 = q0 + np.column_stack([rng.normal(0, 1e-3, (2, 2)), rng.normal(0, 1e-3, 2)])
        ref = np.zeros((1, 4))
        collide = np.zeros(1, dtype=np.bool_)
        marked = np.ones(2, dtype=np.bool_)
        assert mark_pairs(pair_i, pair_j, 1, marked, q0, ref, radius, 2, -1.0, collide) == 1
        # mark_pairs with a threshold just below the measure collides, just above does not:
        # read the measure by bisection of the threshold (on a copy: a pair marked remembers
        # its pose).
        low, high = 0.0, 1.0
        for _ in range(60):
            middle = 0.5 * (low + high)
            if mark_pairs(pair_i, pair_j, 1, marked, q1, ref.copy(), radius, 2, middle, collide):
                low = middle
            else:
                high = middle
        measure = high
        for _ in range(20):
            p_body = rng.uniform(-1, 1, 2) * radius[0] / math.sqrt(2)
            q_body = rng.uniform(-1, 1, 2) * radius[1] / math.sqrt(2)
            before = (q0[1, :2] + _rotation(q0[1, 2]) @ q_body) - (q0[0, :2]
                                                                   + _rotation(q0[0, 2]) @ p_body)
            after = (q1[1, :2] + _rotation(q1[1, 2]) @ q_body) - (q1[0, :2]
                                                                  + _rotation(q1[0, 2]) @ p_body)
            assert np.linalg.norm(after - before) <= measure * (1 + 1e-9)
        shared = q0.copy()
        shared[:, :2] += rng.normal(0, 1.0, 2)
        assert not mark_pairs(pair_i, pair_j, 1, marked, shared, ref, radius, 2, 1e-12, collide)


def test_mark_pairs_collides_the_pairs_of_marked_rows_that_moved_relative_to_themselves():
    """Rows 0, 1, 2 are grains (radius 0.5), row 3 a wall; pairs (0, 1), (1, 2), (3, 2). After
    a shared translation nothing is collided; a turn of grain 2 by 1e-3 (5e-4 at its bound)
    collides its pairs beyond a threshold of 4e-4, not beyond 6e-4; a wall's angle counts for
    nothing; a pair with no marked row is never collided, and a negative threshold collides
    every pair of a marked row. A pair marked remembers its pose."""
    pair_i, pair_j = np.array([0, 1, 3]), np.array([1, 2, 2])
    radius = np.full(3, 0.5)
    q = np.array([[0.0, 0.0, 0.1], [1.0, 0.0, 0.2], [2.0, 0.0, 0.3], [0.0, -1.0, 0.0]])
    ref = np.zeros((3, 4))
    collide = np.zeros(3, dtype=np.bool_)
    every = np.ones(4, dtype=np.bool_)
    assert mark_pairs(pair_i, pair_j, 3, every, q, ref, radius, 3, -1.0, collide) == 3
    np.testing.assert_array_equal(ref[0], [1.0, 0.0, 0.1, 0.2])
    moved = q.copy()
    moved[:, :2] += [0.3, -0.2]
    assert mark_pairs(pair_i, pair_j, 3, every, moved, ref, radius, 3, 1e-9, collide) == 0
    moved[2, 2] += 1e-3
    moved[3, 2] += 1.0  # a wall's angle
    assert mark_pairs(pair_i, pair_j, 3, every, moved, ref.copy(), radius, 3, 6e-4, collide) == 0
    only_0 = np.array([True, False, False, False])
    assert mark_pairs(pair_i, pair_j, 3, only_0, moved, ref, radius, 3, 4e-4, collide) == 0
    assert mark_pairs(pair_i, pair_j, 3, every, moved, ref, radius, 3, 4e-4, collide) == 2
    assert collide.tolist() == [False, True, True]
    # The pairs marked measure from where they are now; the others from where they were.
    np.testing.assert_array_equal(ref[1], [moved[2, 0] - moved[1, 0], moved[2, 1] - moved[1, 1],
                                           moved[1, 2], moved[2, 2]])
    np.testing.assert_array_equal(ref[0], [1.0, 0.0, 0.1, 0.2])
    assert mark_pairs(pair_i, pair_j, 3, every, moved, ref, radius, 3, 1e-9, collide) == 0
    assert mark_pairs(pair_i, pair_j, 3, only_0, moved, ref, radius, 3, -1.0, collide) == 1
    assert collide.tolist() == [True, False, False]
