"""Solve a contacts-only problem with the engine's sweep (shared by the oracle and block tests)."""

import numpy as np

from granfrac.nscd.blocks import N_GROUPS, group_interactions, split_bodies
from granfrac.nscd.engine import no_bonds
from granfrac.nscd.interactions import bond_arrays, contact_arrays
from granfrac.nscd.solver import CRITERIA, solve_interactions


def solve_contacts(p: dict, tol: float, max_iter: int, criterion: str = "impulse"):
    """Sweep the contacts of ``p`` (v, inv_m, c_i, c_j, normal, c_ri, c_rj, c_w, mu, unmin, and
    centres: one row per body, the last one a wall) from zero impulses, in the engine's
    two-block order, stopped by ``criterion`` (nscd.solver). Returns (v⁺, r, sweeps); ``p`` is
    left as it was."""
    nc = len(p["c_i"])
    n_rows = len(p["v"])
    block = split_bodies(p["centres"][:, 0], n_rows - 1, n_rows)
    c_order, c_start = np.zeros(nc, dtype=np.int64), np.zeros(N_GROUPS + 1, dtype=np.int64)
    group_interactions(nc, p["c_i"], p["c_j"], block, c_order, c_start)
    contacts = contact_arrays(nc)._replace(
        i=p["c_i"], j=p["c_j"], normal=p["normal"], ri=p["c_ri"], rj=p["c_rj"], w=p["c_w"],
        mu=p["mu"], unmin=p["unmin"], order=c_order, start=c_start)
    v = p["v"].copy()
    sweeps, _ = solve_interactions(v, p["inv_m"], contacts, nc, bond_arrays(no_bonds()), tol,
                                   max_iter, True, np.zeros((N_GROUPS, 2)), CRITERIA[criterion],
                                   np.zeros_like(v), 0.0)
    return v, contacts.r, sweeps
