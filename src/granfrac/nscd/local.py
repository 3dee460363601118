"""The local frame of one interaction: H_α, W_αα = H_α M⁻¹ H_αᵀ, and impulses on the bodies.

An interaction joins rows i and j at lever arms r_i, r_j (from each centre to the point) with a
unit normal n from i to j and the tangent t = (-n_y, n_x). A material point moves at
v + ω perp(r), so its velocity along a unit vector a is v·a + ω (r × a) with
r × a = r_x a_y - r_y a_x. Hence the local relative velocity (DESIGN Appendix A)

    u_n = (v_j - v_i)·n + ω_j (r_j × n) - ω_i (r_i × n),   and the same with t,

and the 2×2 Delassus block, with m⁻¹ and I⁻¹ the inverse mass and inertia of each body,

    W_nn = Σ m⁻¹ + I⁻¹ (r × n)²,  W_nt = Σ I⁻¹ (r × n)(r × t),  W_tt = Σ m⁻¹ + I⁻¹ (r × t)²

(n·t = 0 removes the translational cross term). An impulse r = (r_n, r_t) acts as +P on j and
-P on i, P = r_n n + r_t t, and turns each body by I⁻¹ (r × P) = I⁻¹ (r_n (r × n) + r_t (r × t)).

So H_α is the normal and the four lever-arm products: a step stores them once per interaction
as its *frame* row (n_x, n_y, r_i × n, r_i × t, r_j × n, r_j × t), which every sweep reads.
"""

from __future__ import annotations

import numpy as np

from granfrac.jit import njit

# Columns of a frame row.
FRAME_SIZE = 6


@njit(cache=True, inline="always")
def unsigned(index):
    """``index`` as an unsigned integer. Numba indexes an array with a signed integer through
    a test for a negative index (counted from the end); an unsigned one goes straight to the
    element. The kernels' row, pair and body indices are never negative, and a sweep's updates
    form a chain of dependent loads and stores whose every instruction counts: 5 to 8% of a
    solve, more of the element-wise kernels (docs/performance.md)."""
    return np.uint64(index)


@njit(cache=True, inline="always")
def set_frame(frame, k, rix, riy, rjx, rjy, nx, ny):
    """frame[k] = (n_x, n_y, r_i × n, r_i × t, r_j × n, r_j × t) with t = (-n_y, n_x)."""
    frame[k, 0] = nx
    frame[k, 1] = ny
    frame[k, 2] = rix * ny - riy * nx
    frame[k, 3] = rix * nx + riy * ny
    frame[k, 4] = rjx * ny - rjy * nx
    frame[k, 5] = rjx * nx + rjy * ny


@njit(cache=True, inline="always")
def frame_velocity(v, i, j, frame, k):
    """(u_n, u_t) of the point on j relative to the point on i. v: (n_rows, 3)."""
    nx = frame[k, 0]
    ny = frame[k, 1]
    dvx = v[j, 0] - v[i, 0]
    dvy = v[j, 1] - v[i, 1]
    un = dvx * nx + dvy * ny + v[j, 2] * frame[k, 4] - v[i, 2] * frame[k, 2]
    ut = dvy * nx - dvx * ny + v[j, 2] * frame[k, 5] - v[i, 2] * frame[k, 3]
    return un, ut


@njit(cache=True, inline="always")
def apply_frame_impulse(v, inv_m, i, j, frame, k, rn, rt):
    """Add the velocity change of impulse (rn, rt): +P on j, -P on i. inv_m: (n_rows, 3)."""
    nx = frame[k, 0]
    ny = frame[k, 1]
    px = rn * nx - rt * ny
    py = rn * ny + rt * nx
    v[j, 0] += inv_m[j, 0] * px
    v[j, 1] += inv_m[j, 1] * py
    v[j, 2] += inv_m[j, 2] * (rn * frame[k, 4] + rt * frame[k, 5])
    v[i, 0] -= inv_m[i, 0] * px
    v[i, 1] -= inv_m[i, 1] * py
    v[i, 2] -= inv_m[i, 2] * (rn * frame[k, 2] + rt * frame[k, 3])


@njit(cache=True, inline="always")
def frame_delassus(inv_m, i, j, frame, k):
    """(W_nn, W_nt, W_tt) of the interaction of frame row k."""
    ani = frame[k, 2]
    ati = frame[k, 3]
    anj = frame[k, 4]
    atj = frame[k, 5]
    w_nn = inv_m[i, 0] + inv_m[j, 0] + inv_m[i, 2] * ani * ani + inv_m[j, 2] * anj * anj
    w_nt = inv_m[i, 2] * ani * ati + inv_m[j, 2] * anj * atj
    w_tt = inv_m[i, 0] + inv_m[j, 0] + inv_m[i, 2] * ati * ati + inv_m[j, 2] * atj * atj
    return w_nn, w_nt, w_tt


@njit(cache=True)
def apply_row_impulses(row_ij, row_frame, row_r, first, last, v, inv_m):
    """Add the velocity changes of the impulses of rows first:last (bodies row_ij, frames
    row_frame, impulses row_r): the warm start of a sweep. Return their Σ|r|²."""
    norm = 0.0
    for m in range(first, last):
        k = unsigned(m)
        rn = row_r[k, 0]
        rt = row_r[k, 1]
        apply_frame_impulse(v, inv_m, unsigned(row_ij[k, 0]), unsigned(row_ij[k, 1]), row_frame,
                            k, rn, rt)
        norm += rn * rn + rt * rt
    return norm


@njit(cache=True, inline="always")
def rows_to_visit(row_ij, visit, first, last, marks, local):
    """The rows of first:last that a sweep visits: all of them in a full sweep (return last);
    in a local one those with a body marked in ``marks``, written in order to visit[first:end]
    (return end). Branch-free: the skipped rows are where the marks are sparse and scattered."""
    if not local:
        return last
    end = first
    for k in range(first, last):
        visit[end] = k
        end += marks[unsigned(row_ij[k, 0])] | marks[unsigned(row_ij[k, 1])]
    return end
