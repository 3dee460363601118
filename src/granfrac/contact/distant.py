"""Distant contacts: the wide-open contact points that a step leaves out of its rows.

The narrow phase keeps every contact point within ``alert`` (0.05 d) so that a pair is seen
before it touches. Under load most of them are wide open: on the paper's linear branch 83% of
the points are open by more than 1e-3 d with no impulse, while a grain moves by 1e-7 d a step.
Each step would assemble their rows, sweep them two or three times to find r = 0 again, and move
them with their bodies.

A contact is *distant* when its gap exceeds ``distant_gap`` (DISTANT_GAP refresh distances)
and its impulse is zero, and so is the other point of its pair if it has two. The engine sets
which are after every narrow phase, full or partial (``mark_distant``), and leaves them out of
the sweep order: no assembly, no sweep, no end of step; their point, gap and zero impulse stay
as they were set. Such a contact cannot close
unseen. Since it was set, its pair has moved relative to itself by at most 1.75
``refresh_distance`` (contact.persist: else it would have been collided again), so its gap has
shrunk by less than 2 refresh_distance before the step; within the step it shrinks by at most
h (s_i + s_j), with s = θ s(v⁺) + (1 − θ) s(v⁻) a bound on the speed of a body's points,
s(v) = |v_x| + |v_y| + |ω| r_bound (no ω for a wall). So once the step is solved the engine
checks

    g − 2 refresh_distance − h (s_i + s_j) > 0

for every distant contact (``fastest_point`` for all at once, then ``distant_contacts_hold``
one by one if the fastest body does not clear the nearest), and if one fails it solves the step
again with every contact, after a full narrow phase. A distant contact's end-of-step gap is then
positive: its Signorini law holds with r = 0, whatever the restitution.

A row that stays at r = 0 changes neither a velocity nor the stop test's sums, so leaving it
out changes no iterate of the Gauss–Seidel sweep: a step gives the same bits with the distant
contacts swept or not, as long as none of them would have taken an impulse at some sweep (the
energy terms, summed by slices of the rows, may differ in their last bits). The pack does not
use it (stages.deposit): its grains fall and are shaken faster than the check allows.
"""

from __future__ import annotations

import numpy as np

from granfrac.jit import njit

# A contact with no impulse is distant beyond this many refresh distances (so at least
# 8 of them clear after the 2 that its bodies may have moved): at the load's 1e-4 d, 1e-3 d.
DISTANT_GAP = 10.0


@njit(cache=True)
def mark_distant(n_contacts, slot, gap, r, distant_gap, wide, distant):
    """distant[c] for the contacts 0..n_contacts-1 (in pair order, pair slot[c] // 2, at most
    two points a pair): those of the pairs whose every point is open by more than
    distant_gap with a zero impulse (the points of a pair share its normal, contact.detect,
    so they are kept or left out together); wide (n_contacts,) bool is scratch. Return (how
    many, the smallest gap among them or +inf, whether any flag changed). The first pass is
    branch-free: a branch per contact there made the kernel five times slower (measured); a
    branch-free last pass was no faster (43.9 against 41.1 µs for the 15 944 contacts of the
    paper's sample near its peak)."""
    for c in range(n_contacts):
        wide[c] = (gap[c] > distant_gap) & (r[c, 0] == 0.0) & (r[c, 1] == 0.0)
    for c in range(n_contacts - 1):
        if slot[c + 1] >> 1 == slot[c] >> 1:
            both = wide[c] & wide[c + 1]
            wide[c] = both
            wide[c + 1] = both
    count = 0
    nearest = np.inf
    changed = False
    for c in range(n_contacts):
        changed |= distant[c] != wide[c]
        distant[c] = wide[c]
        if wide[c]:
            count += 1
            if gap[c] < nearest:  # not min(): Numba's is slow in a loop
                nearest = gap[c]
    return count, nearest, changed


@njit(cache=True, inline="always")
def _point_speed(v, b, turn):
    """s(v) of row b: |v_x| + |v_y| + |ω| turn, at least the speed of any point of a body that
    reaches ``turn`` from its centre, without a square root."""
    return abs(v[b, 0]) + abs(v[b, 1]) + abs(v[b, 2]) * turn


@njit(cache=True, inline="always")
def _step_speed(v_start, v, b, radius_bound, n_bodies, theta):
    """θ s(v⁺) + (1 − θ) s(v⁻) of row b (v_start = v⁻, v = v⁺; a wall does not turn): no
    point of the body moves faster over the step. (The turn radius chosen once, not in each
    s: the loop of ``fastest_point`` then runs ten times faster, measured.)"""
    turn = radius_bound[b] if b < n_bodies else 0.0
    return theta * _point_speed(v, b, turn) + (1.0 - theta) * _point_speed(v_start, b, turn)


@njit(cache=True)
def fastest_point(v_start, v, radius_bound, n_bodies, theta):
    """The largest ``_step_speed`` of all rows."""
    fastest = 0.0
    for b in range(v.shape[0]):
        speed = _step_speed(v_start, v, b, radius_bound, n_bodies, theta)
        if speed > fastest:  # not max(): Numba's is slow in a loop
            fastest = speed
    return fastest


@njit(cache=True)
def distant_contacts_hold(n_contacts, distant, i, j, gap, v_start, v, radius_bound, n_bodies,
                          theta, shrink, h):
    """Whether every distant contact stays open over the step: gap − shrink − h (s_i + s_j) > 0
    with s of ``_step_speed`` and shrink = 2 refresh_distance."""
    for c in range(n_contacts):
        if distant[c]:
            motion = h * (_step_speed(v_start, v, i[c], radius_bound, n_bodies, theta)
                          + _step_speed(v_start, v, j[c], radius_bound, n_bodies, theta))
            if gap[c] - shrink - motion <= 0.0:
                return False
    return True
