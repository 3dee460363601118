"""Warm starting across a broad-phase rebuild: every surviving pair keeps its two slots.

``remap_slots`` matches the pairs of the old and the new list by key; end to end, a scene whose
Verlet list is rebuilt between two steps must take the same next steps, to the bit, as the same
scene without the rebuild (a list only holds more or fewer pairs beyond the alert distance, and
those have no contact points).
"""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from granfrac.contact.broad import BroadPhase
from granfrac.contact.detect import remap_slots
from granfrac.geometry.polygon import bodies_from_shapes, regular_polygon
from granfrac.nscd.engine import Engine, StepParameters
from granfrac.state import box_walls

keys = st.sets(st.integers(0, 400), max_size=60).map(lambda s: np.array(sorted(s), np.int64))


@settings(max_examples=60, deadline=None)
@given(old=keys, new=keys, seed=st.integers(0, 2**32 - 1))
def test_remap_keeps_surviving_slots_and_empties_new_ones(old, new, seed):
    rng = np.random.default_rng(seed)
    n_old, n_new = len(old), len(new)
    # Buffers longer than the lists: what lies beyond n_old (here keys of the new list, with
    # other slots) must not be read.
    spare = 5
    old_key = np.concatenate([old, rng.choice(new, spare) if n_new else np.zeros(spare, int)])
    old_feature = rng.integers(-1, 4096, 2 * (n_old + spare))
    old_r = rng.normal(size=(2 * (n_old + spare), 2))
    new_feature = np.full(2 * (n_new + spare), 12345, np.int64)
    new_r = np.full((2 * (n_new + spare), 2), np.nan)
    remap_slots(old_key, n_old, old_feature, old_r, new, n_new, new_feature, new_r)
    where_old = {int(k): p for p, k in enumerate(old)}
    for p, key in enumerate(new):
        slots = [2 * p, 2 * p + 1]
        if int(key) in where_old:
            k = where_old[int(key)]
            np.testing.assert_array_equal(new_feature[slots], old_feature[[2 * k, 2 * k + 1]])
            np.testing.assert_array_equal(new_r[slots], old_r[[2 * k, 2 * k + 1]])
        else:
            np.testing.assert_array_equal(new_feature[slots], [-1, -1])
    # Nothing is written beyond the new list.
    assert np.all(new_feature[2 * n_new:] == 12345)


def settling_scene(seed=2):
    """A 4 × 4 lattice of pentagons and discs in a box, under gravity, with random velocities."""
    rng = np.random.default_rng(seed)
    n_side = 4
    radius = rng.uniform(0.35, 0.5, n_side * n_side)
    k = np.arange(radius.size)
    centres = np.column_stack([(k % n_side + 0.5) * 1.05, (k // n_side + 0.5) * 1.05])
    shapes = [r if m % 3 == 0 else regular_polygon(5, r, rng.uniform(0, 2 * np.pi))
              for m, r in enumerate(radius)]
    bodies = bodies_from_shapes(shapes, centres, 0.0)
    bodies.velocity[:] = rng.normal(0.0, 0.02, (radius.size, 2))
    bodies.omega[:] = rng.normal(0.0, 0.02, radius.size)
    walls = box_walls(0.0, n_side * 1.05, 0.0, n_side * 1.05 + 0.5)
    # The narrow phase at every step: a rebuild forces a full pass, which kept contacts skip.
    return Engine(bodies, walls, StepParameters(dt=0.1, gravity=(0.0, -1e-2), tol=1e-6,
                                                refresh_distance=0.0))


def slots_by_key(engine):
    """{pair key: (features of its two slots, impulses of its two slots)}."""
    broad = engine.broad
    return {int(key): (engine.slot_feature[2 * p:2 * p + 2].copy(),
                       engine.slot_r[2 * p:2 * p + 2].copy())
            for p, key in enumerate(broad.pair_key[:broad.n_pairs])}


def assert_same_slots(a, b):
    """Pairs in both lists hold the same slots (an empty slot's impulse is not read: it may be
    anything); a pair in one list only holds empty slots."""
    slots_a, slots_b = slots_by_key(a), slots_by_key(b)
    for key in slots_a.keys() | slots_b.keys():
        if key in slots_a and key in slots_b:
            np.testing.assert_array_equal(slots_a[key][0], slots_b[key][0])
            full = slots_a[key][0] >= 0
            np.testing.assert_array_equal(slots_a[key][1][full], slots_b[key][1][full])
        else:
            feature = (slots_a.get(key) or slots_b.get(key))[0]
            np.testing.assert_array_equal(feature, [-1, -1], err_msg=f"pair {key}")


def assert_same_step(a, b, stats_a, stats_b):
    assert stats_a == stats_b
    nc = a.n_contacts
    assert b.n_contacts == nc
    for name in ("i", "j", "feature", "r", "normal", "gap"):
        np.testing.assert_array_equal(getattr(a.contacts, name)[:nc],
                                      getattr(b.contacts, name)[:nc], err_msg=name)
    np.testing.assert_array_equal(a.v, b.v)
    np.testing.assert_array_equal(a.q, b.q)


def listed(engine):
    return set(engine.broad.pair_key[:engine.broad.n_pairs].tolist())


def test_a_rebuild_between_two_steps_changes_nothing():
    a, b, cold = settling_scene(), settling_scene(), settling_scene()
    # Lockstep until A's list is still valid, a fresh list would both drop pairs of it and add
    # others, and many contacts carry warm impulses.
    for _ in range(1000):
        fresh = BroadPhase(a.n_bodies, a.q.shape[0], a.params.alert, a.params.margin)
        fresh.rebuild(a.q, a.radius_bound, a.wall_normal, a.wall_active)
        keys = set(fresh.pair_key[:fresh.n_pairs].tolist())
        warm = a.slot_feature[: 2 * a.broad.n_pairs] >= 0
        if (not a.broad.stale(a.q, a.wall_normal) and keys - listed(a) and listed(a) - keys
                and np.count_nonzero(a.slot_r[: 2 * a.broad.n_pairs][warm, 0]) >= 10):
            break
        for e in (a, b, cold):
            e.step()
    else:
        raise AssertionError("no step with a valid list that a rebuild would change")
    for e in (b, cold):
        e.broad.invalidate()
        e.detect()
    assert listed(b) == keys
    # Surviving pairs carried their slots over; pairs new to B's list start empty.
    assert_same_slots(a, b)
    cold.slot_feature[:] = -1  # the same rebuild, without the remap
    rebuilds_a, rebuilds_b = a.broad.n_rebuilds, b.broad.n_rebuilds
    stats_a, stats_b = a.step(), b.step()
    cold.step()
    # A stepped on its old list and B on its new one.
    assert (a.broad.n_rebuilds, b.broad.n_rebuilds) == (rebuilds_a, rebuilds_b)
    # Without the warm start the same step ends elsewhere: the comparison has teeth.
    assert not np.array_equal(cold.v, a.v)
    for _ in range(5):
        assert_same_step(a, b, stats_a, stats_b)
        assert_same_slots(a, b)
        stats_a, stats_b = a.step(), b.step()
