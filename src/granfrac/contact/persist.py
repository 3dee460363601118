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
the next step runs a narrow phase for the pairs of the bodies that have moved by more than a
quarter of it (the marked bodies, whose positions are then remembered again).

Of those pairs, only the ones that have moved *relative to each other* are collided
(``mark_pairs``): a motion that two bodies share moves their kept points exactly and changes no
gap. Each candidate pair remembers the relative pose of its bodies at its own last narrow phase,
and its motion since is

    m = |Δ(x_j − x_i)| + |Δθ_i| r_i + |Δθ_j| r_j      (no turn for a wall),

which bounds the change of the vector between any point of i and any point of j, so of their
gap. A pair is collided once m exceeds PAIR_SHARE × ``refresh_distance``. A pair is looked at
whenever one of its bodies is marked. After a look, the body marked then moves by at most half
``refresh_distance`` before it is marked again, and the other, unmarked at the look (at most a
quarter from its own mark), by at most a quarter and a half. So a pair's motion since its last
narrow phase stays below (PAIR_SHARE + 5/4) ``refresh_distance``, 1.75 of it (plus twice the
largest motion of a body in one step, by which a half is crossed), below the 2 of the two
bodies' own bounds when every pair of a marked body was collided (contact.distant reads it).
Under load most of the motion is the sample's own shortening, shared by neighbours: near the
paper's peak a pass, at nearly every step, collides about 60 pairs, where it collided every
pair of its 300 or so marked bodies before (docs/performance.md). A stage that refreshes every
pair (``local_refresh`` off: the pack) collides every pair of a marked body. A full narrow
phase runs when the broad phase is rebuilt and whenever a stage asks for one.
``refresh_distance`` is far below ``alert``, so that no pair the last pass left out can have
come into touch.
"""

from __future__ import annotations

import math

from granfrac.jit import njit, prange
from granfrac.nscd.local import frame_velocity, unsigned

# A pair of a marked body is collided again once it has moved relative to itself by this share of
# refresh_distance since its last narrow phase (mark_pairs).
PAIR_SHARE = 0.5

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


@njit(cache=True, inline="always")
def _pair_motion(p, a, b, q, pair_ref, radius_bound, n_bodies):
    """Motion of pair p (rows a, b; b a grain, a a grain or a wall) relative to itself since
    pair_ref[p] (``mark_pairs``): |Δ(x_b − x_a)| + |Δθ_a| r_a + |Δθ_b| r_b."""
    dx = q[b, 0] - q[a, 0] - pair_ref[p, 0]
    dy = q[b, 1] - q[a, 1] - pair_ref[p, 1]
    moved = math.sqrt(dx * dx + dy * dy) + abs(q[b, 2] - pair_ref[p, 3]) * radius_bound[b]
    if a < n_bodies:
        moved += abs(q[a, 2] - pair_ref[p, 2]) * radius_bound[a]
    return moved


@njit(cache=True, parallel=True)
def mark_pairs(pair_i, pair_j, n_pairs, marked, q, pair_ref, radius_bound, n_bodies, threshold,
               collide):
    """collide[p] (n_pairs,) bool: whether the next narrow phase collides pair p, that is one
    of its rows is marked (``mark_moved``) and it has moved relative to itself by more than
    ``threshold`` since its last narrow phase (a negative threshold: every pair of a marked
    row). The pairs marked remember their relative pose now, pair_ref[p] = (x_j − x_i,
    y_j − y_i, θ_i, θ_j): the narrow phase collides them at these coordinates, before the
    step moves them. Return how many are marked."""
    count = 0
    for p in prange(n_pairs):
        a = pair_i[p]
        b = pair_j[p]
        hit = False
        if marked[a] or marked[b]:
            hit = threshold < 0.0 or _pair_motion(p, a, b, q, pair_ref, radius_bound,
                                                  n_bodies) > threshold
        collide[p] = hit
        if hit:
            pair_ref[p, 0] = q[b, 0] - q[a, 0]
            pair_ref[p, 1] = q[b, 1] - q[a, 1]
            pair_ref[p, 2] = q[a, 2]
            pair_ref[p, 3] = q[b, 2]
            count += 1
    return count
