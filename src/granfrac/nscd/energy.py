"""Energy bookkeeping of a step: where the walls' work goes (issue: error and stability).

Over one step every impulse r of an interaction does the work r · ū on the relative motion,
ū = θ u⁺ + (1 - θ) u⁻ (the velocity the positions move with), and a wall moving at v_w gives
the grains the work P · v_w. For θ = ½, ½ v⁺·M v⁺ - ½ v⁻·M v⁻ = P · (v⁺ + v⁻)/2 exactly, so

    W_walls = ΔE_kin + ΔE_elastic + D_friction + D_shocks + D_damping + E_broken + numerical,

with D_friction = -Σ r_t ū_t and D_shocks = -Σ r_n ū_n over the contacts, D_damping the work of
the dampers' part of the bond impulses, E_broken the elastic energy of the interactions when
they broke, and the remainder the θ-method's own dissipation in the springs (zero to first
order); the load stage records every term and their closure.
"""

from __future__ import annotations

from numba import njit

from granfrac.nscd.local import relative_velocity


@njit(cache=True)
def contact_work(n_contacts, c_i, c_j, c_normal, c_ri, c_rj, c_r, v_start, v_end, theta,
                 n_bodies):
    """(D_friction, D_shocks, W_walls) of the contacts over the step just taken."""
    friction = 0.0
    shocks = 0.0
    walls = 0.0
    for c in range(n_contacts):
        i = c_i[c]
        j = c_j[c]
        rix, riy, rjx, rjy = c_ri[c, 0], c_ri[c, 1], c_rj[c, 0], c_rj[c, 1]
        nx, ny = c_normal[c, 0], c_normal[c, 1]
        un1, ut1 = relative_velocity(v_end, i, j, rix, riy, rjx, rjy, nx, ny)
        un0, ut0 = relative_velocity(v_start, i, j, rix, riy, rjx, rjy, nx, ny)
        rn, rt = c_r[c, 0], c_r[c, 1]
        shocks -= rn * (theta * un1 + (1.0 - theta) * un0)
        friction -= rt * (theta * ut1 + (1.0 - theta) * ut0)
        if i >= n_bodies:
            px = rn * nx - rt * ny
            py = rn * ny + rt * nx
            walls += px * v_end[i, 0] + py * v_end[i, 1]
    return friction, shocks, walls


@njit(cache=True)
def damping_work(n_bonds, b_i, b_j, b_normal, b_ri, b_rj, b_cn, b_ct, b_broken, b_u0, v_end,
                 h, theta, implicit):
    """Work of the dampers over the step: their impulse -h C u (u⁺ implicit, u⁻ explicit)
    against ū; positive, the energy they take out."""
    d = 0.0
    for b in range(n_bonds):
        if b_broken[b]:
            continue
        un1, ut1 = relative_velocity(v_end, b_i[b], b_j[b], b_ri[b, 0], b_ri[b, 1], b_rj[b, 0],
                                     b_rj[b, 1], b_normal[b, 0], b_normal[b, 1])
        un0, ut0 = b_u0[b, 0], b_u0[b, 1]
        un = un1 if implicit else un0
        ut = ut1 if implicit else ut0
        d += h * (b_cn[b] * un * (theta * un1 + (1.0 - theta) * un0)
                  + b_ct[b] * ut * (theta * ut1 + (1.0 - theta) * ut0))
    return d
