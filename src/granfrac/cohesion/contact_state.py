"""The contact state of a packing when its bonds are set (DESIGN §6, docs/fidelity.md).

A bonded pair whose grains already touch is rigid in compression from the first step of the
load (the paper's §2.2.1: "a transition from elastic to perfectly rigid behaviour" once grains
come into contact), so the share of touching bonded pairs tells a cemented sample, whose
elastic regime the paste carries, from a jammed one, whose stiffness the contact network sets.

Gaps are the engine's narrow-phase gaps (the same contact points a load step would see), in
units of the mean diameter d. A pair's gap is the smallest gap of its contact points.

- ``contact_touching_share``: bonded pairs with gap <= TOUCH_GAP (1e-4 d);
- ``contact_near_share``: bonded pairs with gap <= NEAR_GAP (1e-3 d), which the paper's peak strain
  (a few 1e-3) closes long before the peak;
- ``contact_points_per_grain``: contact points with gap <= TOUCH_GAP, grain–grain points
  counted for both grains, grain–wall points for the grain, divided by the number of grains;
- ``rattler_share``: grains touching fewer than two bodies (grains or walls), which carry no
  load in a frictional 2D packing.
"""

from __future__ import annotations

import numpy as np

from granfrac.nscd.engine import Engine, StepParameters
from granfrac.state import Bodies, Walls

TOUCH_GAP = 1e-4
NEAR_GAP = 1e-3
RATTLER_CONTACTS = 2


def contact_state(bodies: Bodies, walls: Walls, pairs: np.ndarray) -> dict[str, float]:
    """The four measures of the module docstring, named as in bonds.h5's attrs, for ``bodies``
    between ``walls`` with bonded ``pairs`` ((P, 2) grain indices); every share is in [0, 1]."""
    engine = Engine(bodies, walls, StepParameters(alert=NEAR_GAP, margin=NEAR_GAP))
    nc = engine.detect()
    nb = bodies.n
    contacts = engine.contacts
    rows_i, rows_j, gap = contacts.i[:nc], contacts.j[:nc], contacts.gap[:nc]
    touch = gap <= TOUCH_GAP

    pair_gap = _pair_gaps(rows_i, rows_j, gap, pairs, nb + walls.n)
    n_pairs = max(len(pairs), 1)
    points = np.bincount(rows_j[touch], minlength=nb)
    grain_i = touch & (rows_i < nb)
    points += np.bincount(rows_i[grain_i], minlength=nb)[:nb]

    neighbours = _touching_neighbours(rows_i[touch], rows_j[touch], nb)
    return dict(contact_touching_share=float(np.count_nonzero(pair_gap <= TOUCH_GAP) / n_pairs),
                contact_near_share=float(np.count_nonzero(pair_gap <= NEAR_GAP) / n_pairs),
                contact_points_per_grain=float(points.sum() / max(nb, 1)),
                rattler_share=float(np.count_nonzero(neighbours < RATTLER_CONTACTS) / max(nb, 1)))


def _pair_gaps(rows_i, rows_j, gap, pairs, n_rows) -> np.ndarray:
    """Smallest contact gap of each bonded pair (+inf for pairs beyond NEAR_GAP); ``n_rows``
    counts the grains and the walls, the rows a contact may join."""
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    out = np.full(len(pairs), np.inf)
    if len(gap) == 0:
        return out
    key = np.minimum(rows_i, rows_j) * n_rows + np.maximum(rows_i, rows_j)
    order = np.argsort(key, kind="stable")
    key, gap = key[order], gap[order]
    unique, first = np.unique(key, return_index=True)
    smallest = np.minimum.reduceat(gap, first)
    wanted = np.minimum(pairs[:, 0], pairs[:, 1]) * n_rows + np.maximum(pairs[:, 0], pairs[:, 1])
    at = np.searchsorted(unique, wanted)
    found = (at < len(unique)) & (unique[np.minimum(at, len(unique) - 1)] == wanted)
    out[found] = smallest[at[found]]
    return out


def _touching_neighbours(rows_i, rows_j, n_bodies) -> np.ndarray:
    """Number of distinct bodies (grains or walls) each grain touches."""
    key = np.unique(np.stack([rows_i, rows_j], axis=1), axis=0)
    count = np.bincount(key[:, 1], minlength=n_bodies)[:n_bodies]
    grains = key[:, 0] < n_bodies
    count += np.bincount(key[grains, 0], minlength=n_bodies)[:n_bodies]
    return count
