"""Persistent contacts: the narrow phase's manifolds carried over the steps of slow motion.

Under quasi-static loading a grain moves by about 1e-7 d a step, so the narrow phase finds the
same features touching step after step. Between two narrow phases of a pair the engine keeps its
contact points and moves them with the bodies instead (the manifold's features are kept):

- the gap by the relative normal velocity of the two material points at the step's θ-mean
  velocity v̄ = θ v⁺ + (1 − θ) v⁻, g ← g + h ū_n: the very kinematics that the Signorini
  condition of the step constrains (DESIGN Appendix A), so a closed contact stays closed;
- the contact point with the mean of the two material points' displacements;
- the normal of a grain pair turned by the mean of the two grains' rotations over the step (a
  wall's normal does not turn).

This is exact for a vertex on a face or a wall, and has second-order errors otherwise (a
clipped point sliding along an inclined edge: the slide times the angle between the edges).

Each body (grain or wall) remembers where it was at its last narrow phase. Once one has moved, or
a vertex of it has turned, by more than half of ``refresh_distance`` since (``mark_moved``),
the next step runs the narrow phase again for the pairs of every body that has moved by more
than a quarter of it; the other pairs keep their points.
A pair is collided whenever one of its bodies is, so since its last narrow phase each of its
bodies has moved by at most twice that half: ``refresh_distance``, as when every pair was
collided at once. A full narrow phase runs when the broad phase is rebuilt and whenever a stage
asks for one. ``refresh_distance`` is far below ``alert``, so that no pair the last pass left
out can have come into touch.
"""

from __future__ import annotations

import math

from granfrac.jit import njit
from granfrac.nscd.local import frame_velocity, unsigned

# Below this angle cos θ rounds to 1 and sin θ to θ in double precision (θ²/2 < 2^-55 and
# θ²/6 < 2^-56: under half an ulp), so these are the library's values without its two calls:
# most of a quasi-static step's contacts turn by less (a median of 4e-9 rad on the paper's
# linear branch).
TINY_TURN = 2.0**-27


@njit(cache=True, inline="always")
def turn_cos_sin(turn):
    """(cos turn, sin turn), exact to the last bit for turns below TINY_TURN too."""
    if abs(turn) < TINY_TURN:
        return 1.0, turn
    return math.cos(turn), math.sin(turn)


@njit(cache=True, inline="always")
def advance_contact(k, c, row_ij, row_frame, row_lever, c_normal, c_point, c_gap, v_mean,
                    n_bodies, h):
    """Move contact c with its bodies over a step of length h: c_gap, c_point and c_normal
    (fields of ContactArrays, nscd.interactions) updated in place from row k of the step (its
    bodies, frame and lever arms at the step's start). v_mean (n_rows, 3): θ-mean velocities
    of the step."""
    grains = row_ij[k, 0] < n_bodies
    i = unsigned(row_ij[k, 0])
    j = unsigned(row_ij[k, 1])
    rix, riy, rjx, rjy = row_lever[k, 0], row_lever[k, 1], row_lever[k, 2], row_lever[k, 3]
    un, _ = frame_velocity(v_mean, i, j, row_frame, k)
    c_gap[c] += h * un
    # Material point velocity v + ω perp(r) on each body, averaged.
    px = v_mean[i, 0] - v_mean[i, 2] * riy + v_mean[j, 0] - v_mean[j, 2] * rjy
    py = v_mean[i, 1] + v_mean[i, 2] * rix + v_mean[j, 1] + v_mean[j, 2] * rjx
    c_point[c, 0] += 0.5 * h * px
    c_point[c, 1] += 0.5 * h * py
    if grains:
        nx, ny = c_normal[c, 0], c_normal[c, 1]
        turn = 0.5 * h * (v_mean[i, 2] + v_mean[j, 2])
        cos_t, sin_t = turn_cos_sin(turn)
        c_normal[c, 0] = cos_t * nx - sin_t * ny
        c_normal[c, 1] = sin_t * nx + cos_t * ny


@njit(cache=True)
def mark_moved(q, q_ref, radius_bound, n_bodies, distance, batch, marked):
    """Mark (n_rows,) bool the rows that have moved by more than ``batch`` (<= distance) since
    q_ref — |Δx| + |Δθ| r_bound for a grain, |Δx| for a wall (rows from n_bodies on, which do
    not turn) — and return how many if one has moved by more than ``distance``, else 0.
    Refreshing the rows that are on their way with the one that arrived makes the narrow
    phases rarer."""
    count = 0
    triggered = False
    for b in range(q.shape[0]):
        dx = q[b, 0] - q_ref[b, 0]
        dy = q[b, 1] - q_ref[b, 1]
        moved = math.sqrt(dx * dx + dy * dy)
        if b < n_bodies:
            moved += abs(q[b, 2] - q_ref[b, 2]) * radius_bound[b]
        marked[b] = moved > batch
        count += marked[b]
        if moved > distance:
            triggered = True
    return count if triggered else 0


@njit(cache=True)
def remember_positions(q, q_narrow, marked):
    """q_narrow[b] = q[b] for the rows marked (n_rows,) bool, whose pairs a narrow phase has
    just collided; return whether every row was (a full pass). One loop instead of numpy's
    masked copy, which took 41 µs for the paper's 5004 rows, in nearly every step near its
    peak."""
    every = True
    for b in range(q.shape[0]):
        if marked[b]:
            q_narrow[b, 0] = q[b, 0]
            q_narrow[b, 1] = q[b, 1]
            q_narrow[b, 2] = q[b, 2]
        else:
            every = False
    return every
