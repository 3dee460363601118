"""Broad phase: candidate pairs on a cell grid, kept as a Verlet list with a margin.

Two grains are candidates when their bounding circles are within ``reach = alert + margin`` of
each other; a grain and an active wall when the grain's bounding circle is within ``reach`` of the
wall line. The list stays valid until some grain has moved (or a wall has moved towards a grain)
by more than ``margin / 2``, so it is rebuilt only every so many steps (jax-md's neighbour list).

Pairs are written in a fixed order sorted by their key ``i * n_rows + j`` so that the same scene
gives the same list, and warm starting can match pairs across rebuilds by binary search.
"""

from __future__ import annotations

import numpy as np

from granfrac.jit import njit

OVERFLOW = -1


@njit(cache=True)
def detect_pairs(q, radius_bound, n_bodies, wall_normal, wall_active, reach,
                 cell_head, cell_next, pair_i, pair_j, pair_key):
    """Fill the candidate pairs; return their count, or OVERFLOW when the buffers are too small.

    q: (n_rows, 3) coordinates, grains first, then walls (a point of the line in q[:, :2]).
    radius_bound: (n_bodies,) bounding radii.  wall_normal: (n_walls, 2); wall_active: (n_walls,).
    cell_head: (n_cells_max,) int64 scratch; cell_next: (n_bodies,) int64 scratch.
    pair_i, pair_j, pair_key: (capacity,) int64 outputs, sorted by key.
    Grain pairs have i < j; wall pairs have i = the wall's row, j = the grain.
    """
    n_rows = q.shape[0]
    capacity = pair_i.shape[0]
    if n_bodies == 0:
        return 0
    r_max = 0.0
    x_min, y_min = np.inf, np.inf
    x_max, y_max = -np.inf, -np.inf
    for b in range(n_bodies):
        r_max = max(r_max, radius_bound[b])
        x_min = min(x_min, q[b, 0])
        x_max = max(x_max, q[b, 0])
        y_min = min(y_min, q[b, 1])
        y_max = max(y_max, q[b, 1])
    cell = 2.0 * r_max + reach
    nx = int((x_max - x_min) / cell) + 1
    ny = int((y_max - y_min) / cell) + 1
    while nx * ny > cell_head.shape[0]:
        # A very sparse scene: coarser cells keep the grid within its buffer.
        cell *= 2.0
        nx = int((x_max - x_min) / cell) + 1
        ny = int((y_max - y_min) / cell) + 1
    for c in range(nx * ny):
        cell_head[c] = -1
    # Insert in reverse so that each cell's chain lists grains in increasing order.
    for b in range(n_bodies - 1, -1, -1):
        cx = int((q[b, 0] - x_min) / cell)
        cy = int((q[b, 1] - y_min) / cell)
        c = cy * nx + cx
        cell_next[b] = cell_head[c]
        cell_head[c] = b
    count = 0
    for a in range(n_bodies):
        ax = int((q[a, 0] - x_min) / cell)
        ay = int((q[a, 1] - y_min) / cell)
        for cy in range(max(ay - 1, 0), min(ay + 2, ny)):
            for cx in range(max(ax - 1, 0), min(ax + 2, nx)):
                b = cell_head[cy * nx + cx]
                while b != -1:
                    if b > a:
                        dx = q[b, 0] - q[a, 0]
                        dy = q[b, 1] - q[a, 1]
                        reach_ab = radius_bound[a] + radius_bound[b] + reach
                        if dx * dx + dy * dy < reach_ab * reach_ab:
                            if count >= capacity:
                                return OVERFLOW
                            pair_i[count] = a
                            pair_j[count] = b
                            pair_key[count] = a * n_rows + b
                            count += 1
                    b = cell_next[b]
    n_grain_pairs = count
    for w in range(wall_normal.shape[0]):
        if not wall_active[w]:
            continue
        row = n_bodies + w
        for b in range(n_bodies):
            dist = ((q[b, 0] - q[row, 0]) * wall_normal[w, 0]
                    + (q[b, 1] - q[row, 1]) * wall_normal[w, 1])
            if dist < radius_bound[b] + reach:
                if count >= capacity:
                    return OVERFLOW
                pair_i[count] = row
                pair_j[count] = b
                pair_key[count] = row * n_rows + b
                count += 1
    # np.int64: a count that may be a literal 0 would compile the sort a second time.
    _sort_grain_pairs(pair_i, pair_j, pair_key, np.int64(n_grain_pairs))
    return count


@njit(cache=True)
def _sort_grain_pairs(pair_i, pair_j, pair_key, n):
    """Sort the first n pairs by key (wall pairs, written after them, are sorted already).
    Element by element: an array assigned to a slice compiles Numba's shape check and its
    message, seconds of a first run (bench/compile.py)."""
    order = np.argsort(pair_key[:n], kind="mergesort")
    key, first, second = pair_key[:n].copy(), pair_i[:n].copy(), pair_j[:n].copy()
    for k in range(n):
        pair_key[k] = key[order[k]]
        pair_i[k] = first[order[k]]
        pair_j[k] = second[order[k]]


@njit(cache=True)
def largest_displacement(q, q_ref, n_bodies):
    """Largest distance a grain has moved since the reference coordinates were taken."""
    d2 = 0.0
    for b in range(n_bodies):
        dx = q[b, 0] - q_ref[b, 0]
        dy = q[b, 1] - q_ref[b, 1]
        d2 = max(d2, dx * dx + dy * dy)
    return np.sqrt(d2)


@njit(cache=True)
def largest_wall_approach(q, q_ref, n_bodies, wall_normal):
    """Largest distance any wall has moved towards the sample since the reference."""
    d = 0.0
    for w in range(wall_normal.shape[0]):
        row = n_bodies + w
        d = max(d, (q[row, 0] - q_ref[row, 0]) * wall_normal[w, 0]
                + (q[row, 1] - q_ref[row, 1]) * wall_normal[w, 1])
    return d


class BroadPhase:
    """Owns the grid scratch and the pair buffers; rebuilds the list only when needed."""

    def __init__(self, n_bodies: int, n_rows: int, reach: float, margin: float):
        self.n_bodies = n_bodies
        self.reach = reach
        self.margin = margin
        self.cell_head = np.empty(max(4 * n_bodies, 16), dtype=np.int64)
        self.cell_next = np.empty(max(n_bodies, 1), dtype=np.int64)
        capacity = 8 * n_bodies + 16
        self.pair_i = np.empty(capacity, dtype=np.int64)
        self.pair_j = np.empty(capacity, dtype=np.int64)
        self.pair_key = np.empty(capacity, dtype=np.int64)
        self.n_pairs = 0
        self.q_ref = np.zeros((n_rows, 3))
        self.valid = False
        self.n_rebuilds = 0

    def stale(self, q: np.ndarray, wall_normal: np.ndarray) -> bool:
        """True when a grain may have come within ``alert`` of a body it is not paired with."""
        if not self.valid:
            return True
        moved = largest_displacement(q, self.q_ref, self.n_bodies)
        approach = largest_wall_approach(q, self.q_ref, self.n_bodies, wall_normal)
        return 2.0 * moved > self.margin or moved + approach > self.margin

    def rebuild(self, q, radius_bound, wall_normal, wall_active) -> None:
        while True:
            n = detect_pairs(q, radius_bound, self.n_bodies, wall_normal, wall_active,
                             self.reach + self.margin, self.cell_head, self.cell_next,
                             self.pair_i, self.pair_j, self.pair_key)
            if n != OVERFLOW:
                break
            self.grow(2 * self.pair_i.shape[0])
        self.n_pairs = n
        self.q_ref[:] = q
        self.valid = True
        self.n_rebuilds += 1

    def grow(self, capacity: int) -> None:
        """Larger pair buffers (their content is not kept: a rebuild or a restore follows)."""
        self.pair_i = np.empty(capacity, dtype=np.int64)
        self.pair_j = np.empty(capacity, dtype=np.int64)
        self.pair_key = np.empty(capacity, dtype=np.int64)

    def invalidate(self) -> None:
        self.valid = False
