"""Solve a contacts-only problem with the engine's sweep (shared by the oracle and block tests)."""

import numpy as np

from granfrac.nscd.blocks import N_GROUPS, group_interactions, split_bodies
from granfrac.nscd.solver import solve_interactions


def solve_contacts(p: dict, tol: float, max_iter: int):
    """Sweep the contacts of ``p`` (v, inv_m, c_i, c_j, normal, c_ri, c_rj, c_w, mu, unmin, and
    centres: one row per body, the last one a wall) from zero impulses, in the engine's
    two-block order. Returns (v⁺, r, sweeps); ``p`` is left as it was."""
    nc = len(p["c_i"])
    n_rows = len(p["v"])
    block = split_bodies(p["centres"][:, 0], n_rows - 1, n_rows)
    c_order, c_start = np.zeros(nc, dtype=np.int64), np.zeros(N_GROUPS + 1, dtype=np.int64)
    group_interactions(nc, p["c_i"], p["c_j"], block, c_order, c_start)
    v, r = p["v"].copy(), np.zeros((nc, 2))
    e2, e4, ei = np.zeros((0, 2)), np.zeros((0, 4)), np.zeros(0, dtype=np.int64)
    sweeps, _ = solve_interactions(
        v, p["inv_m"], nc, p["c_i"], p["c_j"], p["normal"], p["c_ri"], p["c_rj"], p["c_w"],
        p["mu"], p["unmin"], r, c_order, c_start, 0, ei, ei, e2, e2, e2,
        np.zeros(0, dtype=np.bool_), e4, e2, e2, e2, ei, np.zeros(N_GROUPS + 1, np.int64), tol,
        max_iter, True, np.zeros((N_GROUPS, 2)))
    return v, r, sweeps
