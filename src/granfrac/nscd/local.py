"""The local frame of one interaction: H_α, W_αα = H_α M⁻¹ H_αᵀ, and impulses on the bodies.

An interaction joins rows i and j at lever arms r_i, r_j (from each centre to the point) with a
unit normal n from i to j and the tangent t = (-n_y, n_x). A material point moves at
v + ω perp(r), so its velocity along a unit vector a is v·a + ω (r × a) with
r × a = r_x a_y - r_y a_x. Hence the local relative velocity (DESIGN Appendix A)

    u_n = (v_j - v_i)·n + ω_j (r_j × n) - ω_i (r_i × n),   and the same with t,

and the 2×2 Delassus block, with m⁻¹ and I⁻¹ the inverse mass and inertia of each body,

    W_nn = Σ m⁻¹ + I⁻¹ (r × n)²,  W_nt = Σ I⁻¹ (r × n)(r × t),  W_tt = Σ m⁻¹ + I⁻¹ (r × t)²

(n·t = 0 removes the translational cross term). An impulse r = (r_n, r_t) acts as +P on j and
-P on i, P = r_n n + r_t t.
"""

from __future__ import annotations

from numba import njit


@njit(cache=True, inline="always")
def relative_velocity(v, i, j, rix, riy, rjx, rjy, nx, ny):
    """(u_n, u_t) of the point on j relative to the point on i. v: (n_rows, 3)."""
    tx, ty = -ny, nx
    dvx = v[j, 0] - v[j, 2] * rjy - v[i, 0] + v[i, 2] * riy
    dvy = v[j, 1] + v[j, 2] * rjx - v[i, 1] - v[i, 2] * rix
    return dvx * nx + dvy * ny, dvx * tx + dvy * ty


@njit(cache=True, inline="always")
def apply_impulse(v, inv_m, i, j, rix, riy, rjx, rjy, nx, ny, rn, rt):
    """Add the velocity change of impulse (rn, rt): +P on j, -P on i. inv_m: (n_rows, 3)."""
    px = rn * nx - rt * ny
    py = rn * ny + rt * nx
    v[j, 0] += inv_m[j, 0] * px
    v[j, 1] += inv_m[j, 1] * py
    v[j, 2] += inv_m[j, 2] * (rjx * py - rjy * px)
    v[i, 0] -= inv_m[i, 0] * px
    v[i, 1] -= inv_m[i, 1] * py
    v[i, 2] -= inv_m[i, 2] * (rix * py - riy * px)


@njit(cache=True, inline="always")
def delassus_block(inv_m, i, j, rix, riy, rjx, rjy, nx, ny):
    """(W_nn, W_nt, W_tt) of the interaction."""
    tx, ty = -ny, nx
    ani = rix * ny - riy * nx
    ati = rix * ty - riy * tx
    anj = rjx * ny - rjy * nx
    atj = rjx * ty - rjy * tx
    w_nn = inv_m[i, 0] + inv_m[j, 0] + inv_m[i, 2] * ani * ani + inv_m[j, 2] * anj * anj
    w_nt = inv_m[i, 2] * ani * ati + inv_m[j, 2] * anj * atj
    w_tt = inv_m[i, 0] + inv_m[j, 0] + inv_m[i, 2] * ati * ati + inv_m[j, 2] * atj * atj
    return w_nn, w_nt, w_tt
