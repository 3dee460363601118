"""Energy bookkeeping of a step: where the walls' work goes.

Over one step every impulse r of an interaction does the work r · ū on the relative motion,
ū = θ u⁺ + (1 - θ) u⁻ (the velocity the positions move with), and a wall moving at v_w gives
the grains the work P · v_w. For θ = ½, ½ v⁺·M v⁺ - ½ v⁻·M v⁻ = P · (v⁺ + v⁻)/2 exactly, so

    W_walls = ΔE_kin + ΔE_elastic + D_friction + D_shocks + D_damping + E_broken + numerical,

with D_friction = -Σ r_t ū_t and D_shocks = -Σ r_n ū_n over the contacts, D_damping the work of
the dampers' part of the bond impulses (summed by ``nscd.bonds.end_bonds``, which
has ū at hand), E_broken the elastic energy of the interactions when they broke, and the
remainder the θ-method's own dissipation in the springs (zero to first order); the load stage
records every term and their closure.
"""

from __future__ import annotations

from granfrac.jit import njit
from granfrac.nscd.local import frame_velocity, unsigned


@njit(cache=True, inline="always")
def contact_work(k, row_ij, row_frame, row_r, v_start, v_end, theta, n_bodies):
    """(D_friction, D_shocks, W_walls) of contact row k over the step just taken."""
    wall = row_ij[k, 0] >= n_bodies
    i = unsigned(row_ij[k, 0])
    j = unsigned(row_ij[k, 1])
    un1, ut1 = frame_velocity(v_end, i, j, row_frame, k)
    un0, ut0 = frame_velocity(v_start, i, j, row_frame, k)
    rn, rt = row_r[k, 0], row_r[k, 1]
    walls = 0.0
    if wall:
        nx, ny = row_frame[k, 0], row_frame[k, 1]
        walls = (rn * nx - rt * ny) * v_end[i, 0] + (rn * ny + rt * nx) * v_end[i, 1]
    return (-rt * (theta * ut1 + (1.0 - theta) * ut0), -rn * (theta * un1 + (1.0 - theta) * un0),
            walls)
