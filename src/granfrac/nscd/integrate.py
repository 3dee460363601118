"""The Moreau–Jean θ-method: free velocities and the position update (DESIGN Appendix A).

M (v⁺ - v) = h F_ext + Σ H_αᵀ r_α, and q⁺ = q + h (θ v⁺ + (1 - θ) v). Walls are rows with zero
inverse mass whose velocity is prescribed, so the same update moves them.
"""

from __future__ import annotations

import numpy as np

from granfrac.jit import njit, prange


@njit(cache=True)
def free_velocities(v, n_bodies, gx, gy, h):
    """Add the impulse of gravity over the step to the grains' velocities (skipped when g = 0)."""
    if gx == 0.0 and gy == 0.0:
        return
    for b in range(n_bodies):
        v[b, 0] += h * gx
        v[b, 1] += h * gy


@njit(cache=True)
def update_positions(q, v_start, v_end, h, theta, v_mean):
    """q⁺ = q + h v̄ for every row, v̄ = θ v⁺ + (1 - θ) v, which v_mean (n_rows, 3) receives."""
    for b in range(q.shape[0]):
        for k in range(3):
            v_mean[b, k] = theta * v_end[b, k] + (1.0 - theta) * v_start[b, k]
            q[b, k] += h * v_mean[b, k]


@njit(cache=True, parallel=True)
def update_rotations(q, rot, rot_angle):
    """rot[b] = (cos, sin) of every row's angle, used by all kernels; rot_angle[b] the angle
    they are of (NaN: none yet). Only the rows whose angle differs from it are computed: the
    narrow phase at the start of a step finds the rotations that the end of the last one
    computed, and angles set from outside (a checkpoint's) are still caught. A zero angle is
    always computed: -0.0 == 0.0, but their sines differ in sign."""
    for b in prange(q.shape[0]):
        angle = q[b, 2]
        if angle != rot_angle[b] or angle == 0.0:
            rot[b, 0] = np.cos(angle)
            rot[b, 1] = np.sin(angle)
            rot_angle[b] = angle


@njit(cache=True, parallel=True)
def world_vertices(q, rot, vertex_offsets, vertices, n_bodies, out):
    """World-frame vertices of every polygon. vertices, out: (M, 2); rot from update_rotations."""
    for b in prange(n_bodies):
        c = rot[b, 0]
        s = rot[b, 1]
        for k in range(vertex_offsets[b], vertex_offsets[b + 1]):
            out[k, 0] = q[b, 0] + c * vertices[k, 0] - s * vertices[k, 1]
            out[k, 1] = q[b, 1] + s * vertices[k, 0] + c * vertices[k, 1]


@njit(cache=True)
def kinetic_energy(v, inv_m, n_bodies):
    """Σ ½ m |v|² + ½ I ω² over the grains (a locked rotation, inv_m = 0, adds nothing);
    NaN if any velocity is not finite."""
    e = 0.0
    for b in range(n_bodies):
        e += 0.5 * (v[b, 0] ** 2 + v[b, 1] ** 2) / inv_m[b, 0]
        if inv_m[b, 2] > 0.0:
            e += 0.5 * v[b, 2] ** 2 / inv_m[b, 2]
    return e
