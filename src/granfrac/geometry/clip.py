"""Smoothing at the walls (DESIGN §4, pack step 5): cut a grain to the band between two walls;
and the rim of a Brazilian disc: cut a grain to a circle."""

from __future__ import annotations

import numpy as np
import shapely
from shapely.geometry import Polygon
from shapely.geometry.polygon import orient

from granfrac.geometry.polygon import DEGENERATE_TOL, drop_degenerate_vertices


def clip_to_band(vertices: np.ndarray, y_min: float, y_max: float) -> np.ndarray | None:
    """The part of a convex polygon inside the horizontal band ``y_min <= y <= y_max``.

    ``vertices`` (n, 2) are world-frame and counter-clockwise. Returns the (n', 2) vertices of
    the intersection, counter-clockwise, free of repeated and collinear vertices, with the cut
    edges exactly on ``y = y_min`` / ``y = y_max``; the input itself (copied) when it lies in
    the band; ``None`` when nothing of positive area remains.
    """
    p = np.asarray(vertices, dtype=np.float64)
    lo, hi = p[:, 1].min(), p[:, 1].max()
    if y_min <= lo and hi <= y_max:
        return p.copy()
    if hi <= y_min or lo >= y_max:
        return None
    x_lo, x_hi = p[:, 0].min(), p[:, 0].max()
    pad = x_hi - x_lo
    cut = shapely.clip_by_rect(Polygon(p), x_lo - pad, y_min, x_hi + pad, y_max)
    size = max(x_hi - x_lo, hi - lo)
    ring = _convex_ring(cut, size)
    if ring is None:
        return None
    for y in (y_min, y_max):
        ring[np.abs(ring[:, 1] - y) <= DEGENERATE_TOL * size, 1] = y
    return ring


def clip_to_disc(vertices: np.ndarray, rim: Polygon) -> np.ndarray | None:
    """The part of a convex polygon inside ``rim``, a convex polygon (a circle drawn as a
    regular polygon: the cut faces are its chords).

    ``vertices`` (n, 2) are world-frame and counter-clockwise. Returns the (n', 2) vertices of
    the intersection, counter-clockwise, free of repeated and collinear vertices; the input
    itself (copied) when it lies inside; ``None`` when nothing of positive area remains.
    """
    p = np.asarray(vertices, dtype=np.float64)
    grain = Polygon(p)
    if rim.contains(grain):
        return p.copy()
    return _convex_ring(shapely.intersection(grain, rim), float(np.ptp(p, axis=0).max()))


def _convex_ring(cut, size: float) -> np.ndarray | None:
    """The counter-clockwise vertices of a shapely cut of a convex polygon of extent ``size``,
    without degenerate vertices; None if the cut is empty, of no area or not one polygon."""
    if not isinstance(cut, Polygon) or cut.is_empty or cut.area <= 0.0:
        return None
    ring = np.asarray(orient(cut, 1.0).exterior.coords, dtype=np.float64)[:-1]
    return drop_degenerate_vertices(ring, DEGENERATE_TOL * size)
