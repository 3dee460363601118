"""Nonlinear Gauss–Seidel over all interactions of a step (Jean 1999; DESIGN Appendix A).

Every sweep solves each interaction's local law exactly with the others' impulses frozen, in a
fixed order: the two blocks of ``nscd.blocks`` side by side on two threads (cohesive
interactions, then contacts, each in stored order), then the shared interactions, warm-started
from the previous step's impulses. It stops after ``max_iter`` sweeps, or once a sweep's change
is below ``tol`` by one of two measures (``solver.criterion``, docs/model.md):

- IMPULSE (DESIGN Appendix A): the relative change of all impulses, ‖Δr‖ / ‖r‖ (quadratic
  norm over the interactions). Relative to the whole impulse, not to the step's small increment,
  it passes with a velocity error that scales with tol, not with the motion: under slow loading
  it stops early, and tol must follow the loading speed (docs/accuracy.md).
- VELOCITY: the change of the grains' velocities over the sweep in the kinetic-energy norm,
  relative to their velocities in the same norm,

      ‖v_k − v_{k−1}‖_M / (‖v_k‖_M² + ‖h g‖_M²)^½,   ‖w‖_M² = Σ_b m_b |w_b|² + I_b w_θ,b²,

  where ‖h g‖_M is the velocity that gravity gives over the step (so that a pile at rest has a
  scale). It reads as a relative error of the velocity field, whatever the loading speed.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from granfrac.nscd.blocks import N_BLOCKS, N_GROUPS, SHARED
from granfrac.nscd.bonds import sweep_bonds
from granfrac.nscd.contacts import sweep_contacts
from granfrac.nscd.local import apply_row_impulses

# Below this many interactions a sweep is too short to be worth waking a second thread.
PARALLEL_SWEEP_SIZE = 4000

# The stop tests (solver.criterion), as the kernel takes them.
IMPULSE = 0
VELOCITY = 1
CRITERIA = {"impulse": IMPULSE, "velocity": VELOCITY}


@njit(cache=True)
def solve_interactions(v, inv_m, contacts, n_contacts, bonds, tol, max_iter, implicit_bonds,
                       sums, criterion, v_sweep, floor2):
    """Solve one step's local problems in place; return (sweeps, relative change of the last).

    v (n_rows, 3) enters as the free velocities and leaves as v⁺; the rows of contacts
    (ContactArrays) and bonds (BondArrays, nscd.interactions), in sweep order, hold the
    warm-start impulses on entry (row_r) and the solution on exit; their start arrays are the
    groups of ``blocks.group_interactions``.
    sums (N_GROUPS, 2) and v_sweep (n_rows, 3) are scratch; criterion is IMPULSE or VELOCITY,
    floor2 the squared velocity floor ‖h g‖_M² of the latter. With implicit_bonds false the
    bonds' impulses (explicit forces) are applied once and not swept. The blocks are swept on
    two threads from PARALLEL_SWEEP_SIZE interactions on, one after the other below: the same
    order, so the same result.
    """
    apply_row_impulses(contacts.row_ij, contacts.row_frame, contacts.row_r, 0, n_contacts, v,
                       inv_m)
    apply_row_impulses(bonds.row_ij, bonds.row_frame, bonds.row_r, 0, bonds.start[N_GROUPS], v,
                       inv_m)
    parallel = n_contacts + bonds.i.shape[0] >= PARALLEL_SWEEP_SIZE
    change = 0.0
    if criterion == VELOCITY:
        v_sweep[:] = v
    for sweep in range(1, max_iter + 1):
        if parallel:
            _sweep_blocks_in_parallel(contacts, bonds, implicit_bonds, v, inv_m, sums)
        else:
            for block in range(N_BLOCKS):
                _sweep_group(block, contacts, bonds, implicit_bonds, v, inv_m, sums)
        _sweep_group(SHARED, contacts, bonds, implicit_bonds, v, inv_m, sums)
        if criterion == VELOCITY:
            squared_change, squared_norm = _velocity_change(v, v_sweep, inv_m)
            squared_norm += floor2
        else:
            squared_change = sums[0, 0] + sums[1, 0] + sums[2, 0]
            squared_norm = sums[0, 1] + sums[1, 1] + sums[2, 1]
        change = np.sqrt(squared_change / squared_norm) if squared_norm > 0.0 else 0.0
        if change <= tol:
            return sweep, change
    return max_iter, change


@njit(cache=True, parallel=True)
def _sweep_blocks_in_parallel(contacts, bonds, implicit_bonds, v, inv_m, sums):
    """The two blocks' passes at once (they share no body: nscd.blocks)."""
    for block in prange(N_BLOCKS):
        _sweep_group(block, contacts, bonds, implicit_bonds, v, inv_m, sums)


@njit(cache=True)
def _sweep_group(g, contacts, bonds, implicit_bonds, v, inv_m, sums):
    """One pass over group g: its cohesive interactions (if implicit), then its contacts;
    sums[g] = (Σ|δr|², Σ|r|²)."""
    dc = nc = 0.0
    if implicit_bonds:
        dc, nc = sweep_bonds(bonds, bonds.start[g], bonds.start[g + 1], v, inv_m)
    dk, nk = sweep_contacts(contacts, contacts.start[g], contacts.start[g + 1], v, inv_m)
    sums[g, 0] = dc + dk
    sums[g, 1] = nc + nk


@njit(cache=True)
def _velocity_change(v, v_before, inv_m):
    """(‖v − v_before‖_M², ‖v‖_M²) over the rows of finite mass (walls and locked rotations
    count for nothing); v_before then takes v, for the next sweep."""
    change = 0.0
    norm = 0.0
    for b in range(v.shape[0]):
        for k in range(3):
            if inv_m[b, k] > 0.0:
                d = v[b, k] - v_before[b, k]
                change += d * d / inv_m[b, k]
                norm += v[b, k] * v[b, k] / inv_m[b, k]
            v_before[b, k] = v[b, k]
    return change, norm
