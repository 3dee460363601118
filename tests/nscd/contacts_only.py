"""Solve a contacts-only problem with the engine's sweep (shared by the oracle and block tests)."""

import numpy as np

from granfrac.nscd.blocks import group_interactions, split_bodies
from granfrac.nscd.engine import StepParameters, no_bonds
from granfrac.nscd.interactions import bond_arrays, contact_arrays
from granfrac.nscd.local import FRAME_SIZE, frame_delassus, set_frame
from granfrac.nscd.solver import CRITERIA, solve_interactions, sweep_scratch


def contact_frames(c_i, c_j, c_ri, c_rj, normal, inv_m):
    """The frame rows (nscd.local) and Delassus blocks (W_nn, W_nt, W_tt) of contacts given by
    their bodies, lever arms and normals, in contact order."""
    nc = len(c_i)
    frame = np.zeros((nc, FRAME_SIZE))
    w = np.zeros((nc, 3))
    for c in range(nc):
        set_frame(frame, c, *c_ri[c], *c_rj[c], *normal[c])
        w[c] = frame_delassus(inv_m, c_i[c], c_j[c], frame, c)
    return frame, w


def solve_contacts(p: dict, tol: float, max_iter: int, criterion: str = "impulse",
                   local_level: float = StepParameters.local_level):
    """Sweep the contacts of ``p`` (v, inv_m, c_i, c_j, frame, c_w, mu, unmin, and centres:
    one row per body, the last one a wall) from zero impulses, in the engine's two-block
    order, stopped by ``criterion`` (nscd.solver), with local sweeps at ``local_level`` (the
    engine's default unless given). Returns (v⁺, r, sweeps) with r in contact order; ``p`` is
    left as it was."""
    nc = len(p["c_i"])
    n_rows = len(p["v"])
    block = split_bodies(p["centres"][:, 0], n_rows - 1, n_rows)
    contacts = contact_arrays(nc)
    group_interactions(nc, p["c_i"], p["c_j"], block, np.zeros(nc, dtype=np.bool_),
                       contacts.order, contacts.start)
    order = contacts.order
    contacts.row_ij[:] = np.column_stack([p["c_i"], p["c_j"]])[order]
    contacts.row_frame[:] = p["frame"][order]
    contacts.row_law[:] = np.column_stack([p["c_w"], p["mu"], p["unmin"]])[order]
    v = p["v"].copy()
    sweeps, _, _ = solve_interactions(v, p["inv_m"], contacts, nc, bond_arrays(no_bonds()), tol,
                                   max_iter, True, CRITERIA[criterion], 0.0, local_level,
                                   sweep_scratch(n_rows))
    contacts.r[order[:nc]] = contacts.row_r[:nc]
    return v, contacts.r, sweeps
