"""Two blocks of the Gauss–Seidel sweep that two threads can sweep at once.

The grains are split at their median abscissa into a left and a right block. An interaction
between two grains of one block changes only that block's velocities, so the two blocks'
interactions are swept at the same time, each in its stored order; then the interactions that
join the blocks or touch a wall (a wall row is shared by both) are swept. This is an ordinary
Gauss–Seidel sweep in one fixed order, so a step gives the same bits on one thread or on two.
"""

from __future__ import annotations

import numpy as np

from granfrac.jit import njit

# Group of an interaction: 0 and 1 the blocks, SHARED the rest; start arrays have N_GROUPS + 1.
N_BLOCKS = 2
SHARED = N_BLOCKS
N_GROUPS = N_BLOCKS + 1


def split_bodies(x: np.ndarray, n_bodies: int, n_rows: int) -> np.ndarray:
    """Block of each row (n_rows,): 0 left of the grains' median abscissa, 1 right, walls -1."""
    label = np.full(n_rows, -1, dtype=np.int64)
    if n_bodies:
        order = np.argsort(x[:n_bodies], kind="stable")
        label[order[: n_bodies // 2]] = 0
        label[order[n_bodies // 2:]] = 1
    return label


@njit(cache=True)
def group_interactions(n, rows_i, rows_j, label, skip, order, start):
    """Order of the interactions 0..n-1 but those with skip set (broken cohesive ones), grouped
    (block 0, block 1, shared) and stable within a group; start (N_GROUPS + 1,) the first
    position of each group, then the number of interactions ordered."""
    start[:] = 0
    for k in range(n):
        if not skip[k]:
            start[_group(label[rows_i[k]], label[rows_j[k]]) + 1] += 1
    for g in range(N_GROUPS):
        start[g + 1] += start[g]
    n_ordered = start[N_GROUPS]
    # Fill each group from its end, walking backwards: stable, and no cursor array needed.
    for k in range(n - 1, -1, -1):
        if skip[k]:
            continue
        g = _group(label[rows_i[k]], label[rows_j[k]])
        last = start[g + 1] - 1
        order[last] = k
        start[g + 1] = last
    # start[g + 1] now holds the first position of group g: shift back.
    for g in range(N_GROUPS):
        start[g] = start[g + 1]
    start[N_GROUPS] = n_ordered


@njit(cache=True, inline="always")
def _group(label_i, label_j):
    return label_i if label_i == label_j and label_i >= 0 else SHARED
