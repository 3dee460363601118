"""Narrow-phase driver: contact points of every candidate pair, with warm-start impulses.

Each candidate pair ``p`` owns two slots ``2p`` and ``2p + 1`` that remember, from one step to the
next, the feature id and the impulse of each of its contact points (Box2D's manifold ids). A new
point whose feature id matches a remembered one starts from that impulse.

A narrow phase can also be run for some pairs only (contact.persist): the pairs marked in a
``collide`` mask (n_pairs,) are collided again and the others keep their points. When every pair
collided keeps its number of points (nearly always under slow loading), the new points are
written over the old ones in place (``refresh_contacts``); otherwise the list is packed again
(``pack_refreshed``) from those fresh points and the kept points of the other pairs, which the
slots hold with each point's gap, normal and position: the list that a narrow phase of the
marked pairs (``detect_contacts`` with that mask) gives, without colliding them twice.
"""

from __future__ import annotations

import warnings

import numpy as np
from numba import NumbaPerformanceWarning

from granfrac.contact.narrow import (collide_discs, collide_polygon_disc, collide_polygons,
                                     collide_wall_disc, collide_wall_polygon)
from granfrac.jit import njit, prange
from granfrac.slices import N_SLICES, slice_bounds
from granfrac.state import DISC


@njit(cache=True, inline="always")
def _collide(a, b, n_bodies, kind, q, radius_bound, vertex_offsets, world_vertices, wall_normal,
             alert, gap, normal, point, feature):
    """Contact points of rows a and b (a may be a wall); normal from a to b.

    The narrow-phase kernels are inlined (numba ``inline="always"``): a call that passes arrays
    costs their reference counting, which made the pentagon pair three times slower.
    """
    vb = world_vertices[vertex_offsets[b]:vertex_offsets[b + 1]]
    cb = q[b, :2]
    if a >= n_bodies:
        wp = q[a, :2]
        wn = wall_normal[a - n_bodies]
        if kind[b] == DISC:
            return collide_wall_disc(wp, wn, cb, radius_bound[b], alert, gap, normal, point,
                                     feature)
        return collide_wall_polygon(wp, wn, vb, alert, gap, normal, point, feature)
    # The Verlet list holds pairs within alert + margin: most need no narrow phase this step.
    dx = q[b, 0] - q[a, 0]
    dy = q[b, 1] - q[a, 1]
    reach = radius_bound[a] + radius_bound[b] + alert
    if dx * dx + dy * dy > reach * reach:
        return 0
    va = world_vertices[vertex_offsets[a]:vertex_offsets[a + 1]]
    ca = q[a, :2]
    if kind[a] == DISC:
        if kind[b] == DISC:
            return collide_discs(ca, radius_bound[a], cb, radius_bound[b], alert, gap, normal,
                                 point, feature)
        count = collide_polygon_disc(vb, ca, radius_bound[a], alert, gap, normal, point, feature)
        normal[0] = -normal[0]
        normal[1] = -normal[1]
        return count
    if kind[b] == DISC:
        return collide_polygon_disc(va, cb, radius_bound[b], alert, gap, normal, point, feature)
    return collide_polygons(va, vb, alert, gap, normal, point, feature)


# _collide_marked has no parallel loop: Numba says so once, when it compiles it.
warnings.filterwarnings("ignore", r"(?s).*def _collide_marked\(", NumbaPerformanceWarning)


@njit(cache=True, parallel=True)
def _collide_marked(first, last, pair_i, pair_j, n_bodies, kind, q, radius_bound,
                    vertex_offsets, world_vertices, wall_normal, alert, collide, gap, normal,
                    point, feature, count):
    """The narrow phase of the pairs first:last marked in collide: the points of
    pair p into slots 2p, 2p + 1 of gap, normal, point and feature, their number into count[p]
    (the other pairs' slots and counts are left as they are).

    One serial kernel that the parallel drivers call once per slice of the pairs: the narrow
    phase, inlined here, is compiled once (39 s, bench/compile.py) instead of in each
    driver's parallel loop (about 100 s each). ``parallel=True`` without a parallel loop still
    runs Numba's parallel pipeline, whose code is that of the loops' bodies; without it the
    narrow phase ran 13–15% slower (docs/performance.md).
    """
    for p in range(first, last):
        a = pair_i[p]
        b = pair_j[p]
        if collide[p]:
            s = 2 * p
            count[p] = _collide(a, b, n_bodies, kind, q, radius_bound, vertex_offsets,
                                world_vertices, wall_normal, alert, gap[s:s + 2], normal[s],
                                point[s:s + 2], feature[s:s + 2])


@njit(cache=True, inline="always")
def _kept(p, slot_feature, slot_gap, slot_normal, slot_point, gap, normal, point, feature):
    """The kept points of pair p from its slots (a prefix of 2p, 2p + 1): their count."""
    count = 0
    for s in range(2 * p, 2 * p + 2):
        if slot_feature[s] < 0:
            break
        gap[count] = slot_gap[s]
        normal[count, 0] = slot_normal[s, 0]
        normal[count, 1] = slot_normal[s, 1]
        point[count, 0] = slot_point[s, 0]
        point[count, 1] = slot_point[s, 1]
        feature[count] = slot_feature[s]
        count += 1
    return count


@njit(cache=True, parallel=True)
def detect_contacts(pair_i, pair_j, n_pairs, n_bodies, kind, q, radius_bound, vertex_offsets,
                    world_vertices, wall_normal, alert, mu_pp, mu_pw, collide, slot_feature,
                    slot_r, slot_gap, slot_normal, slot_point, c_i, c_j, c_normal, c_point,
                    c_gap, c_mu, c_feature, c_slot, c_r, pair_count):
    """Fill the contact arrays from the candidate pairs; return the number of contacts.

    collide (P,) bool: the pairs marked are collided, the others keep the points in their
    slots (all marked: a full narrow phase; contact.persist ``mark_pairs``). slot_feature (2P,)
    int64 and slot_r (2P, 2) hold last step's feature ids and impulses per slot (-1: empty),
    slot_gap (2P,),
    slot_normal and slot_point (2P, 2) their points (``remember_contacts``). Outputs, fields of
    a ContactArrays record (nscd.interactions, capacity >= 2 n_pairs; a parallel kernel takes
    arrays, not the record: Numba 0.68 loses some stores of a parallel loop into a record's
    arrays): c_i, c_j rows; c_normal (C, 2) from i to j; c_point (C, 2) world contact point;
    c_gap (C,) signed gap; c_mu friction coefficient; c_feature, c_slot (C,) int64; c_r (C, 2)
    warm-start impulse (r_n, r_t). pair_count (P,) int64 is scratch.

    The pairs are independent, so their narrow phases run on all threads, each writing into its
    own pair's two slots 2p, 2p + 1 of the outputs; a serial pass then packs the contacts in pair
    order (a contact only ever moves down, onto slots already read).
    """
    for slice_ in prange(N_SLICES):
        first, last = slice_bounds(slice_, n_pairs)
        _keep_unmarked(first, last, collide, slot_feature, slot_gap, slot_normal, slot_point,
                       c_gap, c_normal, c_point, c_feature, pair_count)
        _collide_marked(first, last, pair_i, pair_j, n_bodies, kind, q, radius_bound,
                        vertex_offsets, world_vertices, wall_normal, alert, collide, c_gap,
                        c_normal, c_point, c_feature, pair_count)
    return _pack_points(0, n_pairs, 0, pair_i, pair_j, n_bodies, mu_pp, mu_pw, pair_count,
                        c_gap, c_normal, c_point, c_feature, slot_feature, slot_r, c_i, c_j,
                        c_normal, c_point, c_gap, c_mu, c_feature, c_slot, c_r)


@njit(cache=True, parallel=True)
def pack_refreshed(pair_i, pair_j, n_pairs, n_bodies, mu_pp, mu_pw, collide, slot_feature,
                   slot_r, slot_gap, slot_normal, slot_point, fresh_gap, fresh_normal,
                   fresh_point, fresh_feature, fresh_count, slice_first, c_i, c_j, c_normal,
                   c_point, c_gap, c_mu, c_feature, c_slot, c_r):
    """The contact list after a ``refresh_contacts`` that could not write in place (a pair
    collided gained or lost a point): the list that ``detect_contacts`` gives with the same
    collide mask, from the fresh points that refresh_contacts left in fresh_* and fresh_count
    (the marked pairs') and the kept points in the slots (the others'), without colliding the
    pairs a second time; return the number of contacts. The slots hold the contacts of before
    (``remember_contacts``); the outputs are fields of ContactArrays, as in detect_contacts.

    The points are read from scratch, not from the outputs, so the list is packed on all
    threads: each slice of the pairs from its first contact, slice_first (N_SLICES + 1,)
    int64, counted first.
    """
    for slice_ in prange(N_SLICES):
        first, last = slice_bounds(slice_, n_pairs)
        _keep_unmarked(first, last, collide, slot_feature, slot_gap, slot_normal, slot_point,
                       fresh_gap, fresh_normal, fresh_point, fresh_feature, fresh_count)
        n_points = 0
        for p in range(first, last):
            n_points += fresh_count[p]
        slice_first[slice_ + 1] = n_points
    slice_first[0] = 0
    for slice_ in range(N_SLICES):
        slice_first[slice_ + 1] += slice_first[slice_]
    for slice_ in prange(N_SLICES):
        first, last = slice_bounds(slice_, n_pairs)
        _pack_points(first, last, slice_first[slice_], pair_i, pair_j, n_bodies, mu_pp, mu_pw,
                     fresh_count, fresh_gap, fresh_normal, fresh_point, fresh_feature,
                     slot_feature, slot_r, c_i, c_j, c_normal, c_point, c_gap, c_mu, c_feature,
                     c_slot, c_r)
    return slice_first[N_SLICES]


@njit(cache=True, inline="always")
def _keep_unmarked(first, last, collide, slot_feature, slot_gap, slot_normal, slot_point, gap,
                   normal, point, feature, count):
    """The kept points of the pairs first:last not marked in collide, from their slots into
    slots 2p, 2p + 1 of gap, normal, point and feature; their number into count."""
    for p in range(first, last):
        if not collide[p]:
            s = 2 * p
            count[p] = _kept(p, slot_feature, slot_gap, slot_normal, slot_point, gap[s:s + 2],
                             normal[s:s + 2], point[s:s + 2], feature[s:s + 2])


@njit(cache=True)
def _pack_points(first, last, n_contacts, pair_i, pair_j, n_bodies, mu_pp, mu_pw, count, gap,
                 normal, point, feature, slot_feature, slot_r, c_i, c_j, c_normal, c_point,
                 c_gap, c_mu, c_feature, c_slot, c_r):
    """The contacts of pairs first:last, in pair order from contact n_contacts on, from the
    count[p] points of each pair p in slots 2p, 2p + 1 of gap, normal (the pair's in slot 2p),
    point and feature; each starts from the impulse of the slot point with its feature id
    (``_warm_start``). Return the contact after the last.

    The points may be the contact arrays themselves (detect_contacts, all pairs from contact
    0 on): a contact only ever moves down, onto slots already read."""
    for p in range(first, last):
        a = pair_i[p]
        b = pair_j[p]
        nx = normal[2 * p, 0]
        ny = normal[2 * p, 1]
        for k in range(count[p]):
            src = 2 * p + k
            c = n_contacts
            point_feature = feature[src]
            c_i[c] = a
            c_j[c] = b
            c_normal[c, 0] = nx
            c_normal[c, 1] = ny
            c_point[c, 0] = point[src, 0]
            c_point[c, 1] = point[src, 1]
            c_gap[c] = gap[src]
            c_mu[c] = mu_pw if a >= n_bodies else mu_pp
            c_feature[c] = point_feature
            c_slot[c] = src
            c_r[c, 0], c_r[c, 1] = _warm_start(
                point_feature, slot_feature[2 * p], slot_feature[2 * p + 1],
                slot_r[2 * p, 0], slot_r[2 * p, 1], slot_r[2 * p + 1, 0], slot_r[2 * p + 1, 1])
            n_contacts += 1
    return n_contacts


@njit(cache=True)
def index_pairs(n_contacts, c_slot, n_pairs, pair_first, pair_points):
    """First contact and number of contacts (P,) of every pair: contacts are in pair order, the
    k-th of pair p in slot 2p + k."""
    for p in range(n_pairs):
        pair_first[p] = 0
        pair_points[p] = 0
    for c in range(n_contacts - 1, -1, -1):
        p = c_slot[c] // 2
        pair_first[p] = c
        pair_points[p] += 1


@njit(cache=True, parallel=True)
def refresh_contacts(pair_i, pair_j, n_pairs, n_bodies, kind, q, radius_bound, vertex_offsets,
                     world_vertices, wall_normal, alert, collide, pair_first, pair_points,
                     fresh_gap, fresh_normal, fresh_point, fresh_feature, fresh_count,
                     c_normal, c_point, c_gap, c_feature, c_r):
    """Collide again the pairs marked in collide (n_pairs,) and write their points
    over their contacts, in place, if every one of them keeps its number of points; return
    whether it did (if not, no contact is changed, and ``pack_refreshed`` makes the new list
    from the fresh points).

    pair_first, pair_points (P,) from ``index_pairs``; fresh_* (2P, ...) and fresh_count (P,)
    are scratch; the outputs are fields of ContactArrays (nscd.interactions). A new point keeps
    the impulse of the pair's old point with its feature id, else starts from zero.
    """
    for slice_ in prange(N_SLICES):
        first, last = slice_bounds(slice_, n_pairs)
        for p in range(first, last):
            fresh_count[p] = pair_points[p]
        _collide_marked(first, last, pair_i, pair_j, n_bodies, kind, q, radius_bound,
                        vertex_offsets, world_vertices, wall_normal, alert, collide, fresh_gap,
                        fresh_normal, fresh_point, fresh_feature, fresh_count)
    for p in range(n_pairs):
        if fresh_count[p] != pair_points[p]:
            return False
    for p in prange(n_pairs):
        n_points = pair_points[p]
        if n_points == 0 or not collide[p]:
            continue
        first = pair_first[p]
        last = first + n_points - 1
        feature_0, feature_1 = c_feature[first], c_feature[last]
        rn_0, rt_0, rn_1, rt_1 = c_r[first, 0], c_r[first, 1], c_r[last, 0], c_r[last, 1]
        for k in range(n_points):
            s = 2 * p + k
            c = first + k
            feature = fresh_feature[s]
            c_normal[c, 0] = fresh_normal[2 * p, 0]
            c_normal[c, 1] = fresh_normal[2 * p, 1]
            c_point[c, 0] = fresh_point[s, 0]
            c_point[c, 1] = fresh_point[s, 1]
            c_gap[c] = fresh_gap[s]
            c_feature[c] = feature
            c_r[c, 0], c_r[c, 1] = _warm_start(feature, feature_0, feature_1, rn_0, rt_0, rn_1,
                                               rt_1)
    return True


@njit(cache=True, inline="always")
def _warm_start(feature, feature_0, feature_1, rn_0, rt_0, rn_1, rt_1):
    """The impulse (r_n, r_t) that a new point of feature id ``feature`` starts from: that of
    the pair's remembered point 0 or 1 with its id (-1: none), else zero."""
    if feature == feature_0:
        return rn_0, rt_0
    if feature == feature_1:
        return rn_1, rt_1
    return 0.0, 0.0


@njit(cache=True, parallel=True)
def remember_contacts(n_pairs, n_contacts, c_slot, c_feature, c_r, c_gap, c_normal, c_point,
                      slot_feature, slot_r, slot_gap, slot_normal, slot_point):
    """Store this step's points in the pairs' slots for the next step: feature ids and impulses
    (the warm start), gaps, normals and positions (the points a pair keeps). Each contact has
    a slot of its own, so both loops share their rows between threads. The c_* are fields of
    ContactArrays (a parallel kernel takes arrays, not the record: Numba 0.68 loses some stores
    of a parallel loop into a record's arrays)."""
    for s in prange(2 * n_pairs):
        slot_feature[s] = -1
    for c in prange(n_contacts):
        s = c_slot[c]
        slot_feature[s] = c_feature[c]
        slot_r[s, 0] = c_r[c, 0]
        slot_r[s, 1] = c_r[c, 1]
        slot_gap[s] = c_gap[c]
        slot_normal[s, 0] = c_normal[c, 0]
        slot_normal[s, 1] = c_normal[c, 1]
        slot_point[s, 0] = c_point[c, 0]
        slot_point[s, 1] = c_point[c, 1]


@njit(cache=True)
def remap_slots(old_key, n_old, old_feature, old_r, new_key, n_new, new_feature, new_r):
    """Carry slots over a broad-phase rebuild: pairs are matched by key (both lists sorted)."""
    for p in range(n_new):
        new_feature[2 * p] = -1
        new_feature[2 * p + 1] = -1
        k = np.searchsorted(old_key[:n_old], new_key[p])
        if k < n_old and old_key[k] == new_key[p]:
            for s in range(2):
                new_feature[2 * p + s] = old_feature[2 * k + s]
                new_r[2 * p + s, 0] = old_r[2 * k + s, 0]
                new_r[2 * p + s, 1] = old_r[2 * k + s, 1]
