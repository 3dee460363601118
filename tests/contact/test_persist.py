"""Kept contacts' kinematics (contact.persist): the small turns of a grain pair's normal."""

import math

import numpy as np
from numba import njit

from granfrac.contact.persist import TINY_TURN, remember_positions, turn_cos_sin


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
