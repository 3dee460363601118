"""World-frame outlines of the grains at a recorded position, for maps and ParaView files."""

from __future__ import annotations

import numpy as np

from granfrac.state import DISC, Bodies

# A disc is drawn as the regular polygon of this many vertices inscribed in it.
DISC_SIDES = 24


def grain_outlines(
    bodies: Bodies, center: np.ndarray, angle: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Outlines of all grains placed at ``center`` and rotated by ``angle``.

    bodies : the grains' shapes (body-frame vertices; discs by their radius).
    center : (N, 2) world centres. angle : (N,) body-frame rotations.

    Returns ``vertices`` (M, 2) world coordinates, counter-clockwise per grain, and ``offsets``
    (N + 1,) int64 so that grain ``g`` is ``vertices[offsets[g]:offsets[g + 1]]``.
    """
    local, offsets = _local_outlines(bodies)
    owner = np.repeat(np.arange(bodies.n), np.diff(offsets))
    c, s = np.cos(angle[owner]), np.sin(angle[owner])
    x, y = local[:, 0], local[:, 1]
    world = np.column_stack((x * c - y * s, x * s + y * c)) + center[owner]
    return world, offsets


def split_outlines(vertices: np.ndarray, offsets: np.ndarray) -> list[np.ndarray]:
    """One (m_g, 2) array per grain."""
    return np.split(vertices, offsets[1:-1])


def _local_outlines(bodies: Bodies) -> tuple[np.ndarray, np.ndarray]:
    """Body-frame outlines: polygon vertices as stored, discs as inscribed DISC_SIDES-gons."""
    phi = 2.0 * np.pi * np.arange(DISC_SIDES) / DISC_SIDES
    unit_circle = np.column_stack((np.cos(phi), np.sin(phi)))
    pieces = [
        bodies.radius_bound[g] * unit_circle if bodies.kind[g] == DISC else bodies.polygon(g)
        for g in range(bodies.n)
    ]
    counts = np.array([len(p) for p in pieces], dtype=np.int64)
    offsets = np.concatenate(([0], np.cumsum(counts))).astype(np.int64)
    return np.concatenate(pieces, axis=0).reshape(-1, 2), offsets
