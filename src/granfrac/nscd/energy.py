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

from numba import njit

from granfrac.nscd.local import frame_velocity


# The kernels that sum a step's energies over their rows on two threads sum a fixed number of
# slices of the rows, each in row order; add_slices then adds the slices in order: the same
# bits on one thread or two.
ENERGY_SLICES = 64


@njit(cache=True, inline="always")
def slice_bounds(s, n_rows):
    """Rows [first, last) of slice s of n_rows."""
    size = (n_rows + ENERGY_SLICES - 1) // ENERGY_SLICES
    return s * size, min(n_rows, (s + 1) * size)


@njit(cache=True)
def add_slices(sums, out):
    """out[m] = Σ_s sums[s, m], the slices in order. sums (ENERGY_SLICES, M), out (M,)."""
    out[:] = 0.0
    for s in range(ENERGY_SLICES):
        for m in range(out.shape[0]):
            out[m] += sums[s, m]


@njit(cache=True, inline="always")
def contact_work(k, row_ij, row_frame, row_r, v_start, v_end, theta, n_bodies):
    """(D_friction, D_shocks, W_walls) of contact row k over the step just taken."""
    i = row_ij[k, 0]
    j = row_ij[k, 1]
    un1, ut1 = frame_velocity(v_end, i, j, row_frame, k)
    un0, ut0 = frame_velocity(v_start, i, j, row_frame, k)
    rn, rt = row_r[k, 0], row_r[k, 1]
    walls = 0.0
    if i >= n_bodies:
        nx, ny = row_frame[k, 0], row_frame[k, 1]
        walls = (rn * nx - rt * ny) * v_end[i, 0] + (rn * ny + rt * nx) * v_end[i, 1]
    return (-rt * (theta * ut1 + (1.0 - theta) * ut0), -rn * (theta * un1 + (1.0 - theta) * un0),
            walls)
