"""Clipping grains to the band between the bottom and top walls (pack smoothing)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import Polygon, box

from granfrac.geometry.clip import clip_to_band
from granfrac.geometry.polygon import polygon_properties, regular_polygon


def assert_convex_ccw_clean(vertices: np.ndarray, size: float) -> None:
    """Strictly convex, counter-clockwise, and no vertex repeated or within 1e-12 × size of the
    line through its neighbours."""
    before, after = np.roll(vertices, 1, axis=0), np.roll(vertices, -1, axis=0)
    chord, offset = after - before, vertices - before
    turns = chord[:, 0] * offset[:, 1] - chord[:, 1] * offset[:, 0]
    assert np.all(turns < 0)  # each vertex lies to the right of the chord from before to after
    assert np.all(-turns / np.hypot(*chord.T) > 1e-12 * size)
    assert np.all(np.hypot(*(after - vertices).T) > 1e-12 * size)


@settings(max_examples=200, deadline=None)
@given(st.integers(3, 12), st.floats(0.2, 2.0), st.floats(0, 2 * np.pi), st.floats(0.01, 0.99),
       st.floats(0.0, 1.0))
def test_cut_at_the_bottom_wall(n, radius, phase, level, headroom):
    pentagon = regular_polygon(n, radius, phase) + (1.0, 5.0)
    lo, hi = pentagon[:, 1].min(), pentagon[:, 1].max()
    y_min = lo + level * (hi - lo)
    y_max = hi + headroom
    cut = clip_to_band(pentagon, y_min, y_max)
    reference = Polygon(pentagon).intersection(box(-10, y_min, 10, y_max))
    assert cut is not None
    assert_convex_ccw_clean(cut, radius)
    # Vertices within 1e-12 × size of a wall are moved onto it, which may change the area a little.
    assert polygon_properties(cut)[0] == pytest.approx(reference.area, abs=1e-11 * radius**2)
    on_floor = np.abs(cut[:, 1] - y_min) <= 1e-12 * radius
    assert on_floor.sum() == 2 and np.all(cut[on_floor, 1] == y_min)
    assert np.all(cut[:, 1] >= y_min) and np.all(cut[:, 1] <= y_max)
    # The cut keeps every original vertex inside the band (up to that move).
    inside = pentagon[(pentagon[:, 1] > y_min) & (pentagon[:, 1] < y_max)]
    for vertex in inside:
        assert np.min(np.hypot(*(cut - vertex).T)) < 4e-12 * radius


def test_cut_at_both_walls_has_two_flat_faces():
    square = regular_polygon(4, 1.0, np.pi / 4) * 1.5 + (0.3, 7.0)
    cut = clip_to_band(square, 6.5, 7.25)
    assert cut.shape == (4, 2)
    assert sorted(cut[:, 1].tolist()) == [6.5, 6.5, 7.25, 7.25]
    assert Polygon(cut).exterior.is_ccw


def test_polygon_inside_the_band_is_unchanged():
    pentagon = regular_polygon(5, 0.5, 0.2) + (3.0, 1.0)
    cut = clip_to_band(pentagon, 0.0, 2.0)
    np.testing.assert_array_equal(cut, pentagon)
    assert cut is not pentagon
    touching = clip_to_band(pentagon, pentagon[:, 1].min(), pentagon[:, 1].max())
    np.testing.assert_array_equal(touching, pentagon)


def test_polygon_outside_the_band_is_gone():
    pentagon = regular_polygon(5, 0.5, 0.2)
    assert clip_to_band(pentagon, 1.0, 2.0) is None
    assert clip_to_band(pentagon, -2.0, pentagon[:, 1].min()) is None


def test_cut_through_a_vertex_leaves_no_repeated_vertex():
    diamond = regular_polygon(4, 1.0, 0.0)  # vertices at (±1, 0), (0, ±1)
    cut = clip_to_band(diamond, 0.0, 5.0)
    assert cut.shape == (3, 2)
    assert polygon_properties(cut)[0] == pytest.approx(1.0, rel=1e-14)
    assert sorted(cut[:, 1].tolist()) == [0.0, 0.0, 1.0]
