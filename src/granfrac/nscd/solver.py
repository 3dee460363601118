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

A sweep is full (every interaction) or local (``solver.local_level``: only the interactions of
the grains that the sweep before moved; ``solve_interactions``); only a full sweep may stop the
solve, so either measure keeps its meaning.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from granfrac.jit import njit, prange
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

# Local sweeps (solve_interactions): only after this many full sweeps (a step that they solve,
# as most of a linear branch's are, is swept in full), at most LOCAL_RUN in a row before a full
# one, and only while at most LOCAL_SHARE of the bodies is marked (above it a local sweep costs
# about what a full one does, and converges less).
FULL_FIRST = 3
LOCAL_RUN = 30
LOCAL_SHARE = 0.5


class SweepScratch(NamedTuple):
    """The solver's scratch arrays, owned by the caller."""

    sums: np.ndarray  # (N_GROUPS, 3) per group (Σ|δr|², Σ|r|², interactions visited) of a sweep
    v_before: np.ndarray  # (n_rows, 3) velocities before a sweep (the VELOCITY criterion)
    marks: np.ndarray  # (2, n_rows) uint8, the bodies marked by a sweep and by the one before
    fixed: np.ndarray  # (n_rows,) int64, the rows that are not free (``_list_fixed``) first


def sweep_scratch(n_rows: int) -> SweepScratch:
    """Scratch for a scene of n_rows rows (grains and walls)."""
    return SweepScratch(sums=np.zeros((N_GROUPS, 3)), v_before=np.zeros((n_rows, 3)),
                        marks=np.zeros((2, n_rows), dtype=np.uint8),
                        fixed=np.zeros(n_rows, dtype=np.int64))


@njit(cache=True)
def solve_interactions(v, inv_m, contacts, n_contacts, bonds, tol, max_iter, implicit_bonds,
                       criterion, floor2, local_level, scratch):
    """Solve one step's local problems in place; return (sweeps, relative change of the last
    full sweep, interaction updates: the interactions visited by all sweeps).

    v (n_rows, 3) enters as the free velocities and leaves as v⁺; the rows of contacts
    (ContactArrays) and bonds (BondArrays, nscd.interactions), in sweep order, hold the
    warm-start impulses on entry (row_r) and the solution on exit; their start arrays are the
    groups of ``blocks.group_interactions``. criterion is IMPULSE or VELOCITY, floor2 the
    squared velocity floor ‖h g‖_M² of the latter. With implicit_bonds false the bonds'
    impulses (explicit forces) are applied once and not swept. The blocks are swept on two
    threads from PARALLEL_SWEEP_SIZE interactions on, one after the other below: the same
    order, so the same result.

    Local sweeps (local_level > 0, docs/model.md): a sweep marks the bodies of every
    interaction whose impulse it changed by more than local_level × tol × rms(r) (rms over the
    swept interactions, from the last full sweep or the warm start). Once FULL_FIRST full
    sweeps have not solved the step, after a full sweep that leaves at most LOCAL_SHARE of the
    bodies marked, the next sweeps visit only the interactions with a marked body, until their
    change is below tol or LOCAL_RUN of them have run; then a full sweep, which alone may stop
    the solve. So the stop test is the one of a full sweep, while the sweeps of a local burst
    of breakage cost the part of the sample that moves. local_level = 0: every sweep is full.
    """
    n_bonds = bonds.start[N_GROUPS]
    n_interactions = n_contacts + (n_bonds if implicit_bonds else 0)
    parallel = n_interactions >= PARALLEL_SWEEP_SIZE
    sums = scratch.sums
    norm2 = warm_start(contacts, n_contacts, bonds, n_bonds, v, inv_m, implicit_bonds, parallel,
                        sums)
    marks_in = scratch.marks[0]
    marks_out = scratch.marks[1]
    marks_out[:] = 0
    marking = local_level > 0.0
    n_fixed = _list_fixed(inv_m, scratch.fixed) if marking else 0
    n_free = inv_m.shape[0] - n_fixed
    level2 = _mark_level2(local_level, tol, norm2, n_interactions)
    # np.bool_ and np.int64 below: one type for each argument of the sweeps, so that Numba
    # compiles them once (a literal False or 2, or prange's unsigned index, is a type of its own).
    local = np.bool_(False)
    n_local = 0
    change = 0.0
    updates = 0
    if criterion == VELOCITY:
        _copy_rows(v, scratch.v_before)
    for sweep in range(1, max_iter + 1):
        if parallel:
            _sweep_blocks_in_parallel(contacts, bonds, implicit_bonds, v, inv_m, sums,
                                      marks_in, marks_out, level2, local)
        else:
            for block in range(N_BLOCKS):
                _sweep_group(block, contacts, bonds, implicit_bonds, v, inv_m, sums,
                             marks_in, marks_out, level2, local)
        _sweep_group(np.int64(SHARED), contacts, bonds, implicit_bonds, v, inv_m, sums,
                     marks_in, marks_out, level2, local)
        updates += int(sums[0, 2] + sums[1, 2] + sums[2, 2])
        if not local:
            norm2 = sums[0, 1] + sums[1, 1] + sums[2, 1]
        if criterion == VELOCITY:
            squared_change, squared_norm = _velocity_change(v, scratch.v_before, inv_m)
            squared_norm += floor2
        else:
            squared_change = sums[0, 0] + sums[1, 0] + sums[2, 0]
            squared_norm = norm2
        sweep_change = np.sqrt(squared_change / squared_norm) if squared_norm > 0.0 else 0.0
        if not local:
            change = sweep_change
            if change <= tol:
                return sweep, change, updates
            level2 = _mark_level2(local_level, tol, norm2, n_interactions)
            n_local = 0
        else:
            n_local += 1
        if not marking:
            continue
        marked_share = _unmark_fixed(marks_out, scratch.fixed, n_fixed) / max(n_free, 1)
        # Local next, once the first full sweeps have not solved the step, while few bodies
        # move, until the local sweeps have converged; the last sweep is a full one, whose
        # change is returned.
        local = (sweep >= FULL_FIRST and marked_share <= LOCAL_SHARE and n_local < LOCAL_RUN
                 and not (local and sweep_change <= tol) and sweep + 1 < max_iter)
        marks_in, marks_out = marks_out, marks_in
        marks_out[:] = 0
    return max_iter, change, updates


@njit(cache=True)
def warm_start(contacts, n_contacts, bonds, n_bonds, v, inv_m, implicit_bonds, parallel, sums):
    """Apply the rows' warm-start impulses (the explicit bonds' forces too); return the Σ|r|²
    of those the sweeps solve (sums (N_GROUPS, 3): scratch).

    The contacts, then the cohesive interactions, each group by group: the two blocks (at once
    when ``parallel``: they share no body), then the shared group. Each body so gets its
    impulses in row order, contacts first, as from one pass over all the rows. (The Σ|r|², summed
    by group, may differ in its last bits from one pass's; it sets only the first sweep's
    marking level, whose marks no local sweep reads: FULL_FIRST > 1.)"""
    _apply_groups(contacts.row_ij, contacts.row_frame, contacts.row_r, contacts.start, v, inv_m,
                  parallel, sums)
    norm2 = sums[0, 0] + sums[1, 0] + sums[2, 0]
    _apply_groups(bonds.row_ij, bonds.row_frame, bonds.row_r, bonds.start, v, inv_m, parallel,
                  sums)
    bond_norm2 = sums[0, 0] + sums[1, 0] + sums[2, 0]
    return norm2 + bond_norm2 if implicit_bonds else norm2


@njit(cache=True)
def _apply_groups(row_ij, row_frame, row_r, start, v, inv_m, parallel, sums):
    """The impulses of the rows of each group (``apply_row_impulses``), the blocks' at once
    when ``parallel``; sums[g, 0] = their Σ|r|²."""
    if parallel:
        _apply_blocks_in_parallel(row_ij, row_frame, row_r, start, v, inv_m, sums)
    else:
        for block in range(N_BLOCKS):
            sums[block, 0] = apply_row_impulses(row_ij, row_frame, row_r, start[block],
                                                start[block + 1], v, inv_m)
    sums[SHARED, 0] = apply_row_impulses(row_ij, row_frame, row_r, start[SHARED],
                                         start[SHARED + 1], v, inv_m)


@njit(cache=True, parallel=True)
def _apply_blocks_in_parallel(row_ij, row_frame, row_r, start, v, inv_m, sums):
    """The two blocks' warm starts at once (they share no body: nscd.blocks)."""
    for block in prange(N_BLOCKS):
        sums[block, 0] = apply_row_impulses(row_ij, row_frame, row_r, start[block],
                                            start[block + 1], v, inv_m)


@njit(cache=True)
def _mark_level2(local_level, tol, norm2, n_interactions):
    """The squared impulse change above which a sweep marks an interaction's bodies: that of
    local_level × tol × rms(r); infinite (nothing marked) without local sweeps."""
    if local_level <= 0.0:
        return np.inf
    return (local_level * tol) ** 2 * norm2 / max(n_interactions, 1)


@njit(cache=True)
def _list_fixed(inv_m, fixed):
    """The rows whose velocity the sweeps leave as it is (walls: infinite mass and inertia)
    into fixed[:n]; return n."""
    n_fixed = 0
    for b in range(inv_m.shape[0]):
        if inv_m[b, 0] == 0.0 and inv_m[b, 2] == 0.0:
            fixed[n_fixed] = b
            n_fixed += 1
    return n_fixed


@njit(cache=True)
def _unmark_fixed(marks, fixed, n_fixed):
    """Unmark the rows that are not free (``_list_fixed``, once a solve), which their
    interactions marked; return the number of rows left marked."""
    for f in range(n_fixed):
        marks[fixed[f]] = 0
    n_marked = 0
    for b in range(marks.shape[0]):
        n_marked += marks[b]
    return n_marked


@njit(cache=True, parallel=True)
def _sweep_blocks_in_parallel(contacts, bonds, implicit_bonds, v, inv_m, sums, marks_in,
                              marks_out, level2, local):
    """The two blocks' passes at once (they share no body: nscd.blocks)."""
    for block in prange(N_BLOCKS):
        _sweep_group(np.int64(block), contacts, bonds, implicit_bonds, v, inv_m, sums, marks_in,
                     marks_out, level2, local)


@njit(cache=True)
def _sweep_group(g, contacts, bonds, implicit_bonds, v, inv_m, sums, marks_in, marks_out,
                 level2, local):
    """One pass over group g, full or local: its cohesive interactions (if implicit), then its
    contacts; sums[g] = (Σ|δr|², Σ|r|², interactions visited) over those visited."""
    dc = nc = 0.0
    vc = 0
    if implicit_bonds:
        dc, nc, vc = sweep_bonds(bonds, bonds.start[g], bonds.start[g + 1], v, inv_m, marks_in,
                                 marks_out, level2, local)
    dk, nk, vk = sweep_contacts(contacts, contacts.start[g], contacts.start[g + 1], v, inv_m,
                                marks_in, marks_out, level2, local)
    sums[g, 0] = dc + dk
    sums[g, 1] = nc + nk
    sums[g, 2] = vc + vk


@njit(cache=True)
def _copy_rows(source, target):
    """target[:] = source for two (n, 3) arrays, element by element: an array assigned to a
    slice compiles Numba's shape check and its error message, seconds of a first run's
    compilation (bench/compile.py)."""
    for b in range(source.shape[0]):
        for k in range(3):
            target[b, k] = source[b, k]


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
