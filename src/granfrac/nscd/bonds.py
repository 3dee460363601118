"""Cohesive interactions in the step: spring–dampers between pairs of cohesion points (§2.2).

Each interaction b joins a point fixed in body i to a point fixed in body j. Its frame at the
start of a step is n = (P_j - P_i) / |P_j - P_i| and t = (-n_y, n_x); its displacement is
Δ = (Δ_n, Δ_t) with Δ_n = |P_j - P_i| - l0 (geometric) and Δ_t the accumulated relative
tangential displacement. The paper's law F = -K Δ - C U (Eqs. 1–2 with dampers) is integrated
implicitly at the θ-point of the step (DESIGN Appendix A):

    r = -h K Δ - A u⁺,   A = h (h θ K + C),

a soft bilateral constraint solved in the same Gauss–Seidel sweep as the contacts by

    δr = -(I + A W)⁻¹ (r + h K Δ + A u),

whose 2×2 matrix is inverted once per step. For θ >= ½ it is stable for any K and h. After the
step, Δ_t += h (θ u_t⁺ + (1 - θ) u_t⁻) and Δ_n is measured again; an interaction breaks for good
when Δ_n > Δn_max (tension) or |Δ_t| > Δt_max (shear) — Eqs. (8) and (9).
"""

from __future__ import annotations

import numpy as np

from granfrac.jit import njit, prange
from granfrac.nscd.blocks import N_GROUPS
from granfrac.nscd.local import (apply_frame_impulse, frame_delassus, frame_velocity,
                                 rows_to_visit, set_frame, unsigned)
from granfrac.slices import N_SLICES, slice_bounds

# Columns of an interaction's constants in sweep order (BondArrays.row_const): its cohesion
# points in the frames of i and j, rest length, stiffnesses, damping and breakage thresholds.
PI_X, PI_Y, PJ_X, PJ_Y, L0, KN, KT, CN, CT, DN_MAX, DT_MAX = range(11)
CONST_SIZE = 11


@njit(cache=True, inline="always")
def _world_point(q, rot, body, px, py):
    """World position of a body-frame point; rot[body] = (cos, sin) of its angle."""
    c = rot[body, 0]
    s = rot[body, 1]
    return q[body, 0] + c * px - s * py, q[body, 1] + s * px + c * py


# The parallel kernels take the record's arrays, not the record: Numba 0.68 loses some stores
# of a parallel loop into a record's arrays.


@njit(cache=True, inline="always")
def _distance(xi, yi, xj, yj):
    dx = xj - xi
    dy = yj - yi
    return np.sqrt(dx * dx + dy * dy)


@njit(cache=True, inline="always")
def _set_row(k, i, j, xi, yi, xj, yj, length, q, inv_m, a_n, a_t, hk_dn, hk_dt, row_frame,
             row_law):
    """Row k's frame (nscd.local) for cohesion points (xi, yi) on i and (xj, yj) on j, at
    ``length`` from each other, at coordinates q, and the constants of its implicit law:
    (I + A W)⁻¹ row-major, A = (a_n, a_t) and h K Δ = (hk_dn, hk_dt) (row_law (B, 8))."""
    set_frame(row_frame, k, xi - q[i, 0], yi - q[i, 1], xj - q[j, 0], yj - q[j, 1],
              (xj - xi) / length, (yj - yi) / length)
    w_nn, w_nt, w_tt = frame_delassus(inv_m, i, j, row_frame, k)
    m00 = 1.0 + a_n * w_nn
    m01 = a_n * w_nt
    m10 = a_t * w_nt
    m11 = 1.0 + a_t * w_tt
    det = m00 * m11 - m01 * m10
    row_law[k, 0] = m11 / det
    row_law[k, 1] = -m01 / det
    row_law[k, 2] = -m10 / det
    row_law[k, 3] = m00 / det
    row_law[k, 4] = a_n
    row_law[k, 5] = a_t
    row_law[k, 6] = hk_dn
    row_law[k, 7] = hk_dt


@njit(cache=True)
def order_constants(bonds):
    """Copy the bodies and constants of the intact interactions into sweep order (row_ij,
    row_const of BondArrays), after a new grouping: the kernels of the step then read them
    as one stream instead of gathering a dozen arrays."""
    const = bonds.row_const
    for k in range(bonds.start[N_GROUPS]):
        b = bonds.order[k]
        bonds.row_ij[k, 0] = bonds.i[b]
        bonds.row_ij[k, 1] = bonds.j[b]
        const[k, PI_X] = bonds.point_i[b, 0]
        const[k, PI_Y] = bonds.point_i[b, 1]
        const[k, PJ_X] = bonds.point_j[b, 0]
        const[k, PJ_Y] = bonds.point_j[b, 1]
        const[k, L0] = bonds.l0[b]
        const[k, KN] = bonds.kn[b]
        const[k, KT] = bonds.kt[b]
        const[k, CN] = bonds.cn[b]
        const[k, CT] = bonds.ct[b]
        const[k, DN_MAX] = bonds.dn_max[b]
        const[k, DT_MAX] = bonds.dt_max[b]


@njit(cache=True, inline="always")
def _cohesion_points(k, i, j, const, q, rot):
    """World positions (xi, yi, xj, yj) of the cohesion points of row k, on bodies i and j."""
    xi, yi = _world_point(q, rot, i, const[k, PI_X], const[k, PI_Y])
    xj, yj = _world_point(q, rot, j, const[k, PJ_X], const[k, PJ_Y])
    return xi, yi, xj, yj


@njit(cache=True, inline="always")
def _set_law_row(k, i, j, const, xi, yi, xj, yj, length, q, inv_m, h, theta, dn, dt,
                 row_frame, row_law):
    """``_set_row`` with A = h (h θ K + C) and h K Δ from row k's constants and Δ = (dn, dt)."""
    _set_row(k, i, j, xi, yi, xj, yj, length, q, inv_m,
             h * (h * theta * const[k, KN] + const[k, CN]),
             h * (h * theta * const[k, KT] + const[k, CT]), h * const[k, KN] * dn,
             h * const[k, KT] * dt, row_frame, row_law)


@njit(cache=True, parallel=True)
def assemble_bonds(n_intact, b_order, b_delta, b_r, q, rot, inv_m, h, theta, row_ij, row_const,
                   row_frame, row_law, row_r):
    """The rows of the intact interactions, in sweep order (order_constants): row k, for
    interaction b_order[k], gets its frame and law (``_set_row``) at coordinates q (rot:
    (n_rows, 2) cosines and sines of the angles) and the impulse it last had (the warm start).
    end_bonds writes the same frames and laws for the next step, so this runs only when the
    rows are new (the first step, a new sweep order, a scene changed from outside)."""
    for k in prange(n_intact):
        b = unsigned(b_order[k])
        i = unsigned(row_ij[k, 0])
        j = unsigned(row_ij[k, 1])
        xi, yi, xj, yj = _cohesion_points(k, i, j, row_const, q, rot)
        _set_law_row(k, i, j, row_const, xi, yi, xj, yj, _distance(xi, yi, xj, yj), q, inv_m,
                     h, theta, b_delta[b, 0], b_delta[b, 1], row_frame, row_law)
        row_r[k, 0] = b_r[b, 0]
        row_r[k, 1] = b_r[b, 1]


@njit(cache=True, parallel=True)
def explicit_bond_impulses(n_intact, b_order, b_delta, v, h, row_ij, row_const, row_frame,
                           row_r):
    """Explicit bonds: the impulses r = -h (K Δ + C u⁻) of the rows, from the start-of-step
    velocities v, which the sweep then leaves as they are."""
    for k in prange(n_intact):
        b = b_order[k]
        un, ut = frame_velocity(v, row_ij[k, 0], row_ij[k, 1], row_frame, k)
        row_r[k, 0] = -h * (row_const[k, KN] * b_delta[b, 0] + row_const[k, CN] * un)
        row_r[k, 1] = -h * (row_const[k, KT] * b_delta[b, 1] + row_const[k, CT] * ut)


@njit(cache=True)
def sweep_bonds(bonds, first, last, v, inv_m, marks_in, marks_out, level2, local):
    """One Gauss–Seidel pass over the rows first:last of ``bonds`` (BondArrays), or in a local
    pass (``local``) over those of them with a body marked in marks_in; a row whose impulse
    changes by more than level2^½ marks its bodies in marks_out (nscd.solver). Return
    (Σ|δr|², Σ|r|², rows visited)."""
    ij = bonds.row_ij
    frame = bonds.row_frame
    law = bonds.row_law
    r = bonds.row_r
    change = 0.0
    norm = 0.0
    visit = bonds.row_visit
    end = rows_to_visit(ij, visit, first, last, marks_in, local)
    for m in range(first, end):
        k = unsigned(visit[m] if local else m)
        i = unsigned(ij[k, 0])
        j = unsigned(ij[k, 1])
        un, ut = frame_velocity(v, i, j, frame, k)
        res_n = r[k, 0] + law[k, 6] + law[k, 4] * un
        res_t = r[k, 1] + law[k, 7] + law[k, 5] * ut
        drn = -(law[k, 0] * res_n + law[k, 1] * res_t)
        drt = -(law[k, 2] * res_n + law[k, 3] * res_t)
        apply_frame_impulse(v, inv_m, i, j, frame, k, drn, drt)
        r[k, 0] += drn
        r[k, 1] += drt
        d2 = drn * drn + drt * drt
        if d2 > level2:
            marks_out[i] = marks_out[j] = 1
        change += d2
        norm += r[k, 0] * r[k, 0] + r[k, 1] * r[k, 1]
    return change, norm, end - first


@njit(cache=True, parallel=True)
def end_bonds(n_intact, b_order, b_delta, b_broken, b_r, q, rot, v_start, v, inv_m, h, theta,
              implicit, row_ij, row_const, row_frame, row_law, row_r, sums):
    """End of step for every intact interaction (the rows of assemble_bonds): its impulse back
    to b_r, new Δ (Δ_n from the cohesion points at the new coordinates q, rot; Δ_t advanced by
    h ū_t, u⁻ (v_start) and u⁺ (v) taken in the start-of-step frame as in the sweep) and the
    breakage test; and its energies, summed by slice of the rows (granfrac.slices) into sums
    (N_SLICES, 4): the elastic energy ½ kn Δn² + ½ kt Δt² of those that hold, that energy
    of those broken now, the work of the dampers over the step, -h C u (u⁺ implicit, u⁻
    explicit) against ū = θ u⁺ + (1 - θ) u⁻ (the energy they take out, nscd.energy), and how
    many broke now.

    The cohesion points at the new coordinates are those of the next step's frames: the row of
    an interaction that holds gets its next frame and law here (``_set_row``), the same numbers
    that assemble_bonds would compute from them at the start of the next step.
    """
    const = row_const
    for s in prange(N_SLICES):
        elastic = released = damped = 0.0
        n_new = 0
        first, last = slice_bounds(s, n_intact)
        for m in range(first, last):
            k = unsigned(m)
            b = unsigned(b_order[k])
            i = unsigned(row_ij[k, 0])
            j = unsigned(row_ij[k, 1])
            b_r[b, 0] = row_r[k, 0]
            b_r[b, 1] = row_r[k, 1]
            un1, ut1 = frame_velocity(v, i, j, row_frame, k)
            un0, ut0 = frame_velocity(v_start, i, j, row_frame, k)
            un = un1 if implicit else un0
            ut = ut1 if implicit else ut0
            damped += h * (const[k, CN] * un * (theta * un1 + (1.0 - theta) * un0)
                           + const[k, CT] * ut * (theta * ut1 + (1.0 - theta) * ut0))
            xi, yi, xj, yj = _cohesion_points(k, i, j, const, q, rot)
            length = _distance(xi, yi, xj, yj)
            dt = b_delta[b, 1] + h * (theta * ut1 + (1.0 - theta) * ut0)
            dn = length - const[k, L0]
            b_delta[b, 0] = dn
            b_delta[b, 1] = dt
            energy = 0.5 * (const[k, KN] * dn ** 2 + const[k, KT] * dt ** 2)
            if dn > const[k, DN_MAX] or abs(dt) > const[k, DT_MAX]:
                b_broken[b] = True
                released += energy
                n_new += 1
            else:
                elastic += energy
                _set_law_row(k, i, j, const, xi, yi, xj, yj, length, q, inv_m, h, theta, dn, dt,
                             row_frame, row_law)
        sums[s, 0] = elastic
        sums[s, 1] = released
        sums[s, 2] = damped
        sums[s, 3] = n_new


@njit(cache=True)
def clear_broken(bonds):
    """Zero the impulse of every broken interaction: they leave the rows
    (blocks.group_interactions skips them)."""
    for b in range(bonds.i.shape[0]):
        if bonds.broken[b]:
            bonds.r[b, 0] = bonds.r[b, 1] = 0.0
