"""Nonlinear Gauss–Seidel over all interactions of a step (Jean 1999; DESIGN Appendix A).

Every sweep visits the cohesive interactions, then the contacts, in their fixed stored order,
and solves each one's local law exactly with the others' impulses frozen. It stops when the
relative change of all impulses over a sweep, ‖Δr‖ / ‖r‖ (quadratic norm), is below ``tol`` or
after ``max_iter`` sweeps, warm-started from the previous step's impulses.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from granfrac.cohesion.kernels import apply_bond_impulses, sweep_bonds
from granfrac.nscd.contacts import apply_contact_impulses, sweep_contacts


@njit(cache=True)
def solve_interactions(v, inv_m, n_contacts, c_i, c_j, c_normal, c_ri, c_rj, c_w, c_mu, c_unmin,
                       c_r, n_bonds, b_i, b_j, b_normal, b_ri, b_rj, b_broken, b_minv, b_bias,
                       b_a, b_r, tol, max_iter, implicit_bonds):
    """Solve one step's local problems in place; return (sweeps, relative change of the last).

    v (n_rows, 3) enters as the free velocities and leaves as v⁺; c_r, b_r hold the warm-start
    impulses on entry and the solution on exit. With implicit_bonds false the bonds' impulses
    (explicit forces) are applied once and not swept.
    """
    apply_contact_impulses(n_contacts, c_i, c_j, c_normal, c_ri, c_rj, c_unmin, c_r, v, inv_m)
    apply_bond_impulses(n_bonds, b_i, b_j, b_normal, b_ri, b_rj, b_broken, b_r, v, inv_m)
    n_swept_bonds = n_bonds if implicit_bonds else 0
    change = 0.0
    for sweep in range(1, max_iter + 1):
        dc, nc = sweep_bonds(n_swept_bonds, b_i, b_j, b_normal, b_ri, b_rj, b_broken, b_minv,
                             b_bias, b_a, b_r, v, inv_m)
        dk, nk = sweep_contacts(n_contacts, c_i, c_j, c_normal, c_ri, c_rj, c_w, c_mu, c_unmin,
                                c_r, v, inv_m)
        total = nc + nk
        change = np.sqrt((dc + dk) / total) if total > 0.0 else 0.0
        if change <= tol:
            return sweep, change
    return max_iter, change
