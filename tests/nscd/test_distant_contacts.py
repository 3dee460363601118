"""Distant contacts (contact.distant): wide-open points left out of the rows, never closing
unseen, and the same steps as with every contact swept."""

import copy
from dataclasses import replace

import numpy as np
import pytest

import granfrac.nscd.engine as engine_module
from granfrac.contact.distant import (DISTANT_GAP, distant_contacts_hold, fastest_point,
                                      mark_distant)
from granfrac.geometry.polygon import bodies_from_shapes, regular_polygon
from granfrac.nscd.blocks import N_GROUPS
from granfrac.nscd.engine import Engine, StepParameters
from granfrac.state import box_walls
from test_threads import compressed_lattice


def test_a_contact_is_distant_beyond_the_gap_with_no_impulse_and_so_are_its_pairs_points():
    gap = np.array([2e-3, 2e-3, 5e-4, -1e-4, 1.5e-3, 1e-3, 3e-3, 4e-3])
    slot = np.array([0, 2, 4, 6, 8, 10, 12, 13])  # one point a pair, but the last two
    r = np.zeros((8, 2))
    r[1, 1] = 1e-9  # an impulse, however small, keeps a contact in the rows
    distant, scratch = np.zeros(8, dtype=np.bool_), np.zeros(8, dtype=np.bool_)
    assert mark_distant(8, slot, gap, r, 1e-3, scratch, distant) == (4, 1.5e-3, True)
    assert distant.tolist() == [True, False, False, False, True, False, True, True]
    assert mark_distant(8, slot, gap, r, 1e-3, scratch, distant) == (4, 1.5e-3, False)
    gap[6] = 5e-4  # one point of the pair near: both stay in the rows
    assert mark_distant(8, slot, gap, r, 1e-3, scratch, distant) == (2, 1.5e-3, True)
    assert not distant[6:].any()
    assert mark_distant(8, slot, gap, r, np.inf, scratch, distant) == (0, np.inf, True)
    assert not distant.any()


@pytest.mark.parametrize("seed", range(4))
def test_the_distant_flags_of_a_long_list_are_those_of_its_pairs_taken_one_by_one(seed):
    """A list of pairs of 0, 1 or 2 points, some with an impulse, against a loop over the
    pairs: a pair is distant whole or not at all."""
    rng = np.random.default_rng(seed)
    points = rng.integers(0, 3, 700)
    slot = np.concatenate([2 * p + np.arange(n) for p, n in enumerate(points)])
    n = slot.size
    gap = rng.uniform(0.0, 2e-3, n)
    r = np.where(rng.random((n, 1)) < 0.1, rng.uniform(0.0, 1e-6, (n, 2)), 0.0)
    expected = np.zeros(n, dtype=np.bool_)
    for pair in np.unique(slot >> 1):
        mine = (slot >> 1) == pair
        expected[mine] = np.all((gap[mine] > 1e-3) & (r[mine] == 0.0).all(axis=1))
    distant = rng.random(n) < 0.5
    count, nearest, changed = mark_distant(n, slot, gap, r, 1e-3, np.zeros(n, dtype=np.bool_),
                                           distant)
    assert distant.tolist() == expected.tolist()
    assert (count, nearest, changed) == (expected.sum(), gap[expected].min(), True)


def test_the_speed_bound_is_at_least_that_of_every_point_of_a_body():
    """θ (|v_x| + |v_y| + |ω| r_bound) of v⁺ plus (1 − θ) that of v⁻; a wall's row does not
    turn. Against the vertices of a polygon moving rigidly at random velocities: none is
    faster, and the bound is within √2 + 1 of the fastest."""
    v_start = np.array([[3.0, -4.0, 2.0], [0.0, 1.0, 7.0]])
    v = np.array([[0.0, 0.0, -1.0], [0.0, -3.0, 7.0]])
    assert fastest_point(v_start, v, np.array([0.5]), 1, 0.5) == 0.5 * 0.5 + 0.5 * 8.0
    assert fastest_point(v_start, v, np.array([0.5]), 1, 1.0) == 3.0  # the wall's v⁺
    vertices = regular_polygon(5, 0.5, 0.3)
    radius = np.hypot(vertices[:, 0], vertices[:, 1]).max()
    rng = np.random.default_rng(1)
    for vel in rng.normal(size=(50, 1, 3)):
        bound = fastest_point(vel, vel, np.array([radius]), 1, 0.5)
        moving = np.hypot(vel[0, 0] - vel[0, 2] * vertices[:, 1],
                          vel[0, 1] + vel[0, 2] * vertices[:, 0]).max()
        assert moving <= bound * (1 + 1e-15) and bound <= (np.sqrt(2) + 1) * moving


def test_a_distant_contact_holds_only_while_its_gap_clears_the_motion():
    """gap − shrink − h (s_i + s_j) > 0, contact by contact."""
    distant = np.array([True, False])
    i, j = np.array([0, 0]), np.array([1, 1])
    gap = np.array([1e-3, 0.0])
    v = np.array([[1e-3, 0.0, 0.0], [0.0, -2e-3, 0.0]])  # s = 1e-3 and 2e-3
    args = (2, distant, i, j, gap, v, v, np.array([0.5, 0.5]), 2, 0.5, 2e-4)
    # 1e-3 − 2e-4 − 0.1 × 3e-3 = 5e-4 > 0; a non-distant contact is not looked at.
    assert distant_contacts_hold(*args, 0.1)
    assert not distant_contacts_hold(*args, 0.3)
    v[1, 2] = 4e-3  # turning: 0.5 × 4e-3 more
    assert not distant_contacts_hold(*args, 0.2)


def _walk(engine, steps, thrown):
    for step in range(steps):
        if step % 10 == 0:
            engine.v[thrown, :2] = 5e-3  # 5e-4 d a step, above refresh_distance
        yield engine.step()


def test_most_open_points_are_left_out_and_none_closes_unseen():
    """Grains thrown across a compressed lattice. At the start of every step (its narrow
    phase done) the distant contacts are compared with a full narrow phase at the same
    coordinates: each is still open there, its gap within the 2 refresh_distance by which its
    two bodies may have moved since it was set (contact.distant), and it has no impulse; the
    rows are the other contacts."""
    engine = compressed_lattice()
    thrown = np.arange(0, engine.n_bodies, 97)
    delta = engine.params.refresh_distance
    left_out = []
    compared = 0
    for _ in _walk(engine, 80, thrown):
        start = copy.deepcopy(engine)
        start._step_contacts()  # what the next step sweeps
        c = start.contacts
        nc = start.n_contacts
        distant = start._distant[:nc]
        rows = c.start[N_GROUPS]
        assert rows == nc - np.count_nonzero(distant)
        assert not np.isin(np.flatnonzero(distant), c.order[:rows]).any()
        assert not c.r[:nc][distant].any()
        left_out.append(np.count_nonzero(distant) / nc)
        fresh = copy.deepcopy(start)
        fresh.detect()
        found = {(int(fresh.contacts.i[k]), int(fresh.contacts.j[k]),
                  int(fresh.contacts.feature[k])): float(fresh.contacts.gap[k])
                 for k in range(fresh.n_contacts)}
        for k in np.flatnonzero(distant):
            assert c.gap[k] > DISTANT_GAP * delta
            key = (int(c.i[k]), int(c.j[k]), int(c.feature[k]))
            if key in found:  # a feature still within alert
                assert found[key] > c.gap[k] - 2.0 * delta, (key, found[key], c.gap[k])
                compared += 1
    assert np.mean(left_out) > 0.3 and compared > 1000


def _two_grains(gap):
    """Two unit pentagons side by side, ``gap`` apart along x, in a large box, no gravity."""
    shape = regular_polygon(5, 0.5, 0.0)
    width = shape[:, 0].max() - shape[:, 0].min()
    centre = np.array([[5.0, 5.0], [5.0 + width + gap, 5.0]])
    bodies = bodies_from_shapes([shape, shape], centre, 0.0)
    return Engine(bodies, box_walls(0.0, 20.0, 0.0, 20.0), StepParameters(dt=0.1, tol=1e-10))


@pytest.mark.parametrize("speed", [1e-3, 0.03])
def test_a_distant_contact_that_the_step_closes_is_solved_with_every_contact(speed):
    """Two grains 2e-3 apart (a distant contact: 20 refresh distances) and the left one
    thrown at the other. At 0.03 d/t0 free flight would close the gap within the first step
    (h v = 3e-3): the check fails, the step is solved again with every contact, and the pair
    ends it in touch (its θ-point gap, 2e-3 − h (1 − θ) v = 5e-4, is closed by the impulse),
    then moves on at the common velocity; all as with every contact swept. At 1e-3 the pair
    stays open."""
    engine, every = _two_grains(2e-3), _two_grains(2e-3)
    every.params.leave_out_distant = False
    for e in (engine, every):
        e.v[0, 0] = speed
    impulses = []
    for _ in range(2):
        engine.step()
        every.step()
        np.testing.assert_allclose(engine.v, every.v, rtol=0.0, atol=1e-12)
        np.testing.assert_allclose(engine.q, every.q, rtol=0.0, atol=1e-12)
        impulses.append(engine.contacts.r[: engine.n_contacts, 0].max())
        if speed == 0.03 and len(impulses) == 1:
            assert engine.contacts.gap[0] == pytest.approx(0.0, abs=1e-12)
    assert engine.n_solved_again == (1 if speed == 0.03 else 0)
    if speed == 0.03:
        assert min(impulses) > 0.0
        np.testing.assert_allclose(engine.v[:2, 0], 0.5 * speed, rtol=1e-9)
    else:
        assert max(impulses) == 0.0


def test_a_step_gives_the_same_bits_with_the_distant_contacts_swept_or_not(monkeypatch):
    """The compressed lattice with thrown grains, with every contact swept
    (``DISTANT_GAP`` infinite) and with the distant ones left out: the same stats and the same
    coordinates to the bit, as long as no distant contact would have taken an impulse."""
    runs = {}
    for name, factor in (("left_out", DISTANT_GAP), ("swept", np.inf)):
        monkeypatch.setattr(engine_module, "DISTANT_GAP", factor)
        engine = compressed_lattice()
        thrown = np.arange(0, engine.n_bodies, 97)
        runs[name] = (engine, list(_walk(engine, 80, thrown)))
    (left_out, stats_left), (swept, stats_swept) = runs["left_out"], runs["swept"]
    assert left_out.n_solved_again == 0
    assert [replace(s, updates=0) for s in stats_left] == [
        replace(s, updates=0) for s in stats_swept]
    assert sum(s.updates for s in stats_left) < 0.9 * sum(s.updates for s in stats_swept)
    np.testing.assert_array_equal(left_out.q, swept.q)
    np.testing.assert_array_equal(left_out.v, swept.v)


def test_a_restored_checkpoint_keeps_the_distant_contacts_of_its_narrow_phase():
    """Which contacts are distant is set at a narrow phase, not from the gaps of now: a kept
    contact whose gap has since grown beyond the distant gap stays in the rows, and a
    checkpoint (``kept_contacts``) restores it so, then steps on to the same bits."""
    engine = compressed_lattice()
    thrown = np.arange(0, engine.n_bodies, 97)
    for _ in _walk(engine, 20, thrown):
        pass
    c, nc = engine.contacts, engine.n_contacts
    pair = c.slot[:nc] // 2
    alone = np.bincount(pair, minlength=pair.max() + 1)[pair] == 1
    open_rows = ~engine._distant[:nc] & ~c.r[:nc].any(axis=1) & alone
    k = int(np.flatnonzero(open_rows)[0])
    c.gap[k] = 2.0 * engine._distant_gap()  # as if its bodies had moved apart since
    twin = copy.deepcopy(engine)
    twin.restore_kept_contacts(copy.deepcopy(engine.kept_contacts()))
    np.testing.assert_array_equal(twin._distant[:nc], engine._distant[:nc])
    assert not twin._distant[k]
    assert twin.step() == engine.step()
    np.testing.assert_array_equal(twin.q, engine.q)
