"""Kept contacts' kinematics (contact.persist): the small turns of a grain pair's normal."""

import math

import numpy as np
from numba import njit

from granfrac.contact.persist import TINY_TURN, turn_cos_sin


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
