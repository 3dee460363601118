"""The contact state at bonding on constructed cases: touching, near and apart grains, rattlers."""

from __future__ import annotations

import numpy as np
import pytest

from granfrac.cohesion.contact_state import NEAR_GAP, TOUCH_GAP, contact_state
from granfrac.geometry.polygon import bodies_from_shapes
from granfrac.state import box_walls

SQUARE = 0.5 * np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])


def squares(gaps):
    """Unit squares in a row along x, the k-th gap between square k and k + 1, in a box far
    from all of them (no wall contacts)."""
    x = np.concatenate([[0.0], np.cumsum(1.0 + np.asarray(gaps, dtype=float))])
    center = np.stack([x, np.zeros_like(x)], axis=1)
    bodies = bodies_from_shapes([SQUARE] * len(x), center)
    walls = box_walls(-5.0, x[-1] + 5.0, -5.0, 5.0)
    return bodies, walls


def test_two_touching_squares_face_to_face():
    bodies, walls = squares([0.0])
    state = contact_state(bodies, walls, np.array([[0, 1]]))
    assert state["contact_touching_share"] == 1.0
    assert state["contact_near_share"] == 1.0
    # A face-to-face contact is two contact points, each counted for both grains.
    assert state["contact_points_per_grain"] == pytest.approx(2.0)
    # Each square touches one body only: both are rattlers.
    assert state["rattler_share"] == 1.0


def test_two_squares_apart():
    bodies, walls = squares([0.01])
    state = contact_state(bodies, walls, np.array([[0, 1]]))
    assert state == dict(contact_touching_share=0.0, contact_near_share=0.0,
                         contact_points_per_grain=0.0, rattler_share=1.0)


@pytest.mark.parametrize("gap, touching, near", [
    (0.5 * TOUCH_GAP, 1.0, 1.0),
    (2.0 * TOUCH_GAP, 0.0, 1.0),
    (0.5 * NEAR_GAP + TOUCH_GAP, 0.0, 1.0),
    (2.0 * NEAR_GAP, 0.0, 0.0),
])
def test_thresholds(gap, touching, near):
    bodies, walls = squares([gap])
    state = contact_state(bodies, walls, np.array([[0, 1]]))
    assert state["contact_touching_share"] == touching
    assert state["contact_near_share"] == near


def test_shares_count_bonded_pairs_only_and_walls_count_as_neighbours():
    # Three squares: 0-1 touching, 1-2 apart; bonds 0-1, 1-2 and 0-2 (not neighbours).
    bodies, walls = squares([0.0, 0.05])
    pairs = np.array([[0, 1], [1, 2], [0, 2]])
    state = contact_state(bodies, walls, pairs)
    assert state["contact_touching_share"] == pytest.approx(1.0 / 3.0)
    # Now the box's bottom wall under all three: each square gets a face on it (2 points).
    walls.point[0, 1] = -0.5
    state = contact_state(bodies, walls, pairs)
    assert state["contact_points_per_grain"] == pytest.approx((2 + 2 + 2 * 3) / 3)
    # Squares 0 and 1 touch two bodies (each other and the wall); square 2 the wall only.
    assert state["rattler_share"] == pytest.approx(1.0 / 3.0)
