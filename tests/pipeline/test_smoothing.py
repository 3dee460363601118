"""Smoothing at the walls on constructed samples: the cut's depth and the wall coverage."""

from __future__ import annotations

import numpy as np
import pytest

from granfrac.config import Smoothing
from granfrac.geometry.polygon import bodies_from_shapes
from granfrac.stages.sample import smooth_at_walls
from granfrac.state import box_walls

SQUARE = 0.5 * np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])


def two_rows(top_edge: float):
    """Five unit squares on the bottom wall of a 10 × 5 box, five more whose top faces are at
    ``top_edge``, below the top wall at 5."""
    x = np.arange(5) * 2.0 + 1.0
    center = np.concatenate([np.stack([x, np.full(5, 0.5)], 1),
                             np.stack([x, np.full(5, top_edge - 0.5)], 1)])
    return bodies_from_shapes([SQUARE] * 10, center), box_walls(0.0, 10.0, 0.0, 5.0)


def test_a_well_covered_wall_is_cut_at_the_given_depth():
    bodies, walls = two_rows(5.0)
    _, smoothed_walls, stats = smooth_at_walls(bodies, walls, Smoothing(depth=0.1))
    assert stats["smoothing_depth_bottom"] == stats["smoothing_depth_top"] == 0.1
    assert smoothed_walls.point[1, 1] == pytest.approx(4.9)
    # Five faces of length 1 on a wall 10 wide.
    assert stats["wall_coverage_top"] == pytest.approx(0.5)


def test_a_sparse_wall_is_cut_deeper_until_it_is_covered():
    """The top row stops 0.28 below its wall: the cut goes down by 0.05 d steps to the first
    depth that reaches it, 0.3, and the faces then cover half the wall."""
    bodies, walls = two_rows(4.72)
    smoothed, smoothed_walls, stats = smooth_at_walls(bodies, walls, Smoothing(depth=0.1))
    assert stats["smoothing_depth_bottom"] == 0.1
    assert stats["smoothing_depth_top"] == pytest.approx(0.3)
    assert smoothed_walls.point[1, 1] == pytest.approx(4.7)
    assert stats["wall_coverage_top"] == pytest.approx(0.5)
    assert smoothed.n == 10


def test_without_a_coverage_floor_the_cut_stays_put():
    bodies, walls = two_rows(4.72)
    _, _, stats = smooth_at_walls(bodies, walls, Smoothing(depth=0.1, min_coverage=0.0))
    assert stats["smoothing_depth_top"] == 0.1
    assert stats["wall_coverage_top"] == 0.0
