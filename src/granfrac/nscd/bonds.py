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
from numba import njit, prange

from granfrac.nscd.local import apply_impulse, delassus_block, relative_velocity


@njit(cache=True, inline="always")
def _world_point(q, rot, body, px, py):
    """World position of a body-frame point; rot[body] = (cos, sin) of its angle."""
    c = rot[body, 0]
    s = rot[body, 1]
    return q[body, 0] + c * px - s * py, q[body, 1] + s * px + c * py


# The parallel kernels take the record's arrays, not the record: Numba 0.68 loses some stores
# of a parallel loop into a record's arrays.


@njit(cache=True, parallel=True)
def assemble_bonds(n_bonds, b_i, b_j, b_pi, b_pj, q, rot, b_kn, b_kt, b_cn, b_ct, b_delta,
                   b_broken, v, inv_m, h, theta, b_normal, b_ri, b_rj, b_minv, b_bias, b_a,
                   b_u0):
    """The start of a step for every interaction: its frame normal and lever arms (B, 2) at
    coordinates q (rot: (n_rows, 2) cosines and sines of the angles), and for an intact one the
    constants of the implicit law: (I + A W)⁻¹ (B, 4 row-major), h K Δ (B, 2), A (B, 2) and
    the start-of-step local velocity u⁻ (B, 2)."""
    for b in prange(n_bonds):
        i = b_i[b]
        j = b_j[b]
        xi, yi = _world_point(q, rot, i, b_pi[b, 0], b_pi[b, 1])
        xj, yj = _world_point(q, rot, j, b_pj[b, 0], b_pj[b, 1])
        dx = xj - xi
        dy = yj - yi
        length = np.sqrt(dx * dx + dy * dy)
        if length > 0.0:
            b_normal[b, 0] = dx / length
            b_normal[b, 1] = dy / length
        rix, riy = xi - q[i, 0], yi - q[i, 1]
        rjx, rjy = xj - q[j, 0], yj - q[j, 1]
        b_ri[b, 0], b_ri[b, 1] = rix, riy
        b_rj[b, 0], b_rj[b, 1] = rjx, rjy
        if b_broken[b]:
            continue
        nx, ny = b_normal[b, 0], b_normal[b, 1]
        w_nn, w_nt, w_tt = delassus_block(inv_m, i, j, rix, riy, rjx, rjy, nx, ny)
        a_n = h * (h * theta * b_kn[b] + b_cn[b])
        a_t = h * (h * theta * b_kt[b] + b_ct[b])
        m00 = 1.0 + a_n * w_nn
        m01 = a_n * w_nt
        m10 = a_t * w_nt
        m11 = 1.0 + a_t * w_tt
        det = m00 * m11 - m01 * m10
        b_minv[b, 0] = m11 / det
        b_minv[b, 1] = -m01 / det
        b_minv[b, 2] = -m10 / det
        b_minv[b, 3] = m00 / det
        b_a[b, 0] = a_n
        b_a[b, 1] = a_t
        b_bias[b, 0] = h * b_kn[b] * b_delta[b, 0]
        b_bias[b, 1] = h * b_kt[b] * b_delta[b, 1]
        b_u0[b, 0], b_u0[b, 1] = relative_velocity(v, i, j, rix, riy, rjx, rjy, nx, ny)


@njit(cache=True)
def sweep_bonds(bonds, first, last, v, inv_m):
    """One Gauss–Seidel pass over the intact interactions order[first:last] of ``bonds``;
    return (Σ|δr|², Σ|r|²)."""
    b_r = bonds.r
    change = 0.0
    norm = 0.0
    for k in range(first, last):
        b = bonds.order[k]
        if bonds.broken[b]:
            continue
        i = bonds.i[b]
        j = bonds.j[b]
        rix, riy, rjx, rjy = bonds.ri[b, 0], bonds.ri[b, 1], bonds.rj[b, 0], bonds.rj[b, 1]
        nx, ny = bonds.normal[b, 0], bonds.normal[b, 1]
        un, ut = relative_velocity(v, i, j, rix, riy, rjx, rjy, nx, ny)
        res_n = b_r[b, 0] + bonds.bias[b, 0] + bonds.a[b, 0] * un
        res_t = b_r[b, 1] + bonds.bias[b, 1] + bonds.a[b, 1] * ut
        drn = -(bonds.minv[b, 0] * res_n + bonds.minv[b, 1] * res_t)
        drt = -(bonds.minv[b, 2] * res_n + bonds.minv[b, 3] * res_t)
        apply_impulse(v, inv_m, i, j, rix, riy, rjx, rjy, nx, ny, drn, drt)
        b_r[b, 0] += drn
        b_r[b, 1] += drt
        change += drn * drn + drt * drt
        norm += b_r[b, 0] * b_r[b, 0] + b_r[b, 1] * b_r[b, 1]
    return change, norm


@njit(cache=True)
def apply_bond_impulses(bonds, v, inv_m):
    """Warm start: add the velocity changes of the current impulses of intact interactions."""
    b_r = bonds.r
    for b in range(bonds.i.shape[0]):
        if bonds.broken[b]:
            b_r[b, 0] = 0.0
            b_r[b, 1] = 0.0
            continue
        apply_impulse(v, inv_m, bonds.i[b], bonds.j[b], bonds.ri[b, 0], bonds.ri[b, 1],
                      bonds.rj[b, 0], bonds.rj[b, 1], bonds.normal[b, 0], bonds.normal[b, 1],
                      b_r[b, 0], b_r[b, 1])


@njit(cache=True)
def explicit_bond_impulses(bonds, h):
    """Explicit option: r = h F with F = -K Δ - C u from the start of the step."""
    b_r = bonds.r
    for b in range(bonds.i.shape[0]):
        if bonds.broken[b]:
            b_r[b, 0] = 0.0
            b_r[b, 1] = 0.0
            continue
        b_r[b, 0] = -h * (bonds.kn[b] * bonds.delta[b, 0] + bonds.cn[b] * bonds.u0[b, 0])
        b_r[b, 1] = -h * (bonds.kt[b] * bonds.delta[b, 1] + bonds.ct[b] * bonds.u0[b, 1])


@njit(cache=True, parallel=True)
def end_bonds(n_bonds, b_i, b_j, b_pi, b_pj, b_ri, b_rj, b_normal, b_l0, b_kn, b_kt, b_cn,
              b_ct, b_dn_max, b_dt_max, b_u0, b_delta, b_broken, q, rot, v, h, theta, implicit,
              b_energy, b_broke_now):
    """End of step for every intact interaction: new Δ (Δ_n from the cohesion points at the
    new coordinates q, rot; Δ_t advanced by h ū_t, u⁺ taken in the start-of-step frame as in
    the sweep) and the breakage test (b_broke_now); and its energies in b_energy (B, 3): the
    elastic energy ½ kn Δn² + ½ kt Δt² if it holds, that energy if it broke now, and the work
    of its damper over the step, -h C u (u⁺ implicit, u⁻ explicit) against
    ū = θ u⁺ + (1 - θ) u⁻ (the energy it takes out, nscd.energy). Zeros for one broken before.
    """
    for b in prange(n_bonds):
        b_broke_now[b] = False
        if b_broken[b]:
            b_energy[b, 0] = b_energy[b, 1] = b_energy[b, 2] = 0.0
            continue
        i = b_i[b]
        j = b_j[b]
        un1, ut1 = relative_velocity(v, i, j, b_ri[b, 0], b_ri[b, 1], b_rj[b, 0], b_rj[b, 1],
                                     b_normal[b, 0], b_normal[b, 1])
        un0, ut0 = b_u0[b, 0], b_u0[b, 1]
        un = un1 if implicit else un0
        ut = ut1 if implicit else ut0
        b_energy[b, 2] = h * (b_cn[b] * un * (theta * un1 + (1.0 - theta) * un0)
                              + b_ct[b] * ut * (theta * ut1 + (1.0 - theta) * ut0))
        xi, yi = _world_point(q, rot, i, b_pi[b, 0], b_pi[b, 1])
        xj, yj = _world_point(q, rot, j, b_pj[b, 0], b_pj[b, 1])
        b_delta[b, 1] += h * (theta * ut1 + (1.0 - theta) * ut0)
        b_delta[b, 0] = np.sqrt((xj - xi) ** 2 + (yj - yi) ** 2) - b_l0[b]
        energy = 0.5 * (b_kn[b] * b_delta[b, 0] ** 2 + b_kt[b] * b_delta[b, 1] ** 2)
        if b_delta[b, 0] > b_dn_max[b] or abs(b_delta[b, 1]) > b_dt_max[b]:
            b_broken[b] = True
            b_broke_now[b] = True
            b_energy[b, 0] = 0.0
            b_energy[b, 1] = energy
        else:
            b_energy[b, 0] = energy
            b_energy[b, 1] = 0.0


@njit(cache=True)
def bond_energies(b_energy, b_broke_now, out):
    """Sum the step's energies of end_bonds in interaction order, so that one thread or two
    give the same bits, into out (3,): the elastic energy of the intact interactions, the
    energy released by those broken now and the dampers' work; return how many broke now."""
    n_new = 0
    elastic = 0.0
    released = 0.0
    damped = 0.0
    for b in range(b_energy.shape[0]):
        damped += b_energy[b, 2]
        released += b_energy[b, 1]
        elastic += b_energy[b, 0]
        n_new += b_broke_now[b]
    out[0] = elastic
    out[1] = released
    out[2] = damped
    return n_new
