"""Narrow phases of some pairs only (contact.persist): the pairs of the rows that have moved, and
that have moved relative to themselves, are collided again, the others keep their points;
against a full narrow phase at the same coordinates."""

import copy
from collections import defaultdict

import numpy as np

from granfrac.contact.persist import PAIR_SHARE, mark_moved
from granfrac.state import WALL_TOP
from test_threads import compressed_lattice


def points_by_pair(engine):
    c = engine.contacts
    points = defaultdict(list)
    for k in range(engine.n_contacts):
        points[(int(c.i[k]), int(c.j[k]))].append((float(c.gap[k]), int(c.feature[k])))
    return {pair: sorted(found) for pair, found in points.items()}


def test_mark_moved_measures_translation_and_turn():
    q = np.zeros((3, 3))
    moved = q.copy()
    moved[0, 0] = 2e-4  # a grain translated
    moved[1, 2] = 1e-3  # a grain turned: a vertex 0.5 from its centre moves by 5e-4
    moved[2, 2] = 1.0  # a wall's row: its angle means nothing
    marked = np.zeros(3, dtype=np.bool_)
    assert mark_moved(moved, q, np.array([0.5, 0.5]), 2, 1e-4, 1e-4, marked) == 2
    assert marked.tolist() == [True, True, False]
    # The batch: once one row has moved by the distance, every row beyond the batch's.
    assert mark_moved(moved, q, np.array([0.5, 0.5]), 2, 3e-4, 1e-4, marked) == 2
    assert mark_moved(moved, q, np.array([0.5, 0.5]), 2, 6e-4, 1e-4, marked) == 0


def test_moved_pairs_are_collided_again_and_the_others_kept():
    """A few grains are thrown across a compressed lattice. Whenever a step starts with a
    partial narrow phase, its contacts are compared with a full one at the same coordinates:
    the pairs collided (of the moved grains, moved relative to themselves) give the very same
    points, the others their kept points, off by less than the motion allowed between two
    narrow phases (refresh_distance) and with a point wherever the full narrow phase finds one
    touching. Both ways of a partial pass are
    taken: in place (every pair collided kept its number of points) and by packing the list
    again (some did not)."""
    engine = compressed_lattice()
    thrown = np.arange(0, engine.n_bodies, 97)
    delta = engine.params.refresh_distance
    compared = 0
    in_place = set()
    for step in range(80):
        if step % 10 == 0:
            engine.v[thrown, :2] = 5e-3  # 5e-4 d a step, above refresh_distance
        if engine.partial_pass_due and not engine.full_pass_due:
            partial, full = copy.deepcopy(engine), copy.deepcopy(engine)
            in_place_try = copy.deepcopy(engine)
            if in_place_try._mark_pairs():
                in_place.add(in_place_try._refresh_in_place())
            partial._step_contacts()  # what the step would start from
            full.detect()
            assert not partial.refresh.all() and partial.refresh[thrown].any()
            broad = partial.broad
            collided = {(int(i), int(j)) for i, j, hit in zip(
                broad.pair_i[:broad.n_pairs], broad.pair_j[:broad.n_pairs],
                partial.collide[:broad.n_pairs]) if hit}
            kept, fresh = points_by_pair(partial), points_by_pair(full)
            for pair in kept.keys() | fresh.keys():
                a, b = kept.get(pair, []), fresh.get(pair, [])
                if pair in collided:
                    assert a == b, pair
                else:
                    touching = [gap for gap, _ in b if gap < 0.0]
                    assert len(a) >= len(touching), pair
                    if a and b:
                        assert abs(a[0][0] - b[0][0]) < delta, (pair, a, b)
            compared += 1
        engine.step()
    assert compared >= 10 and in_place == {True, False}
    assert engine.n_partial_passes >= 10 and engine.n_full_passes < 10


def test_a_list_packed_again_from_the_fresh_points_is_that_of_a_narrow_phase():
    """When the pairs collided again cannot be written in place (one gained or lost a point),
    the list packed from the points they were just given and the others' kept points
    (``pack_refreshed``) is the list that a narrow phase of the same marked pairs gives
    (``detect_contacts``, which collides them a second time): every field equal to the bit,
    warm-start impulses included."""
    engine = compressed_lattice()
    thrown = np.arange(0, engine.n_bodies, 97)
    packed_again = 0
    for step in range(80):
        if step % 10 == 0:
            engine.v[thrown, :2] = 5e-3
        if (engine.partial_pass_due and not engine.full_pass_due
                and not engine.broad.stale(engine.q, engine.wall_normal)):
            packed, collided = copy.deepcopy(engine), copy.deepcopy(engine)
            packed._place_vertices()
            if packed._mark_pairs() and not packed._refresh_in_place():
                packed._remember_contacts()
                packed._pack_refreshed()
                collided._mark_pairs()
                collided._place_vertices()
                collided._remember_contacts()
                collided._narrow_phase()
                n = packed.n_contacts
                assert n == collided.n_contacts
                for field in ("i", "j", "normal", "point", "gap", "mu", "feature", "slot", "r"):
                    np.testing.assert_array_equal(getattr(packed.contacts, field)[:n],
                                                  getattr(collided.contacts, field)[:n], field)
                assert np.any(packed.contacts.r[:n] != 0.0)
                packed_again += 1
        engine.step()
    assert packed_again >= 10


def _motions(engine):
    """Each candidate pair's motion relative to itself since its last narrow phase."""
    n = engine.broad.n_pairs
    i, j = engine.broad.pair_i[:n], engine.broad.pair_j[:n]
    q, ref, nb = engine.q, engine.pair_ref[:n], engine.n_bodies
    radius = np.append(engine.radius_bound, 0.0)  # walls do not turn
    turn_i = np.where(i < nb, np.abs(q[i, 2] - ref[:, 2]) * radius[np.minimum(i, nb)], 0.0)
    return (np.hypot(q[j, 0] - q[i, 0] - ref[:, 0], q[j, 1] - q[i, 1] - ref[:, 1])
            + turn_i + np.abs(q[j, 2] - ref[:, 3]) * radius[j])


def test_no_pair_moves_relative_to_itself_beyond_its_bound_between_its_narrow_phases():
    """A settling lattice under a slow wall: at every step, once its contacts are set, each
    candidate pair has moved relative to itself since its last narrow phase by at most
    (PAIR_SHARE + 5/4) refresh_distance plus twice the largest motion of a body in one step
    (contact.persist, the bound that contact.distant reads); and the partial passes left out
    pairs of the marked rows that had not moved relative to themselves."""
    engine = compressed_lattice()
    engine.set_wall_velocity(WALL_TOP, (0.0, -2e-5))
    delta = engine.params.refresh_distance
    largest_step = 0.0
    skipped = 0
    worst = 0.0
    for _ in range(150):
        probe = copy.deepcopy(engine)
        partial = probe.partial_pass_due and not probe.full_pass_due
        probe._step_contacts()
        bound = (PAIR_SHARE + 1.25) * delta + 2.0 * largest_step
        motions = _motions(probe)
        worst = max(worst, motions.max() / bound)
        assert motions.max() <= bound
        if partial:
            n = probe.broad.n_pairs
            pair_i, pair_j = probe.broad.pair_i[:n], probe.broad.pair_j[:n]
            of_marked = probe.refresh[pair_i] | probe.refresh[pair_j]
            skipped += int(np.count_nonzero(of_marked & ~probe.collide[:n]))
        before = engine.q.copy()
        engine.step()
        moved = np.hypot(*(engine.q[:, :2] - before[:, :2]).T)
        moved[:engine.n_bodies] += np.abs(engine.q[:engine.n_bodies, 2]
                                          - before[:engine.n_bodies, 2]) * engine.radius_bound
        largest_step = max(largest_step, moved.max())
    assert engine.n_partial_passes >= 5 and skipped > 0 and worst > 0.2


def test_a_checkpoint_keeps_the_pairs_poses_and_one_without_them_collides_every_pair():
    """kept_contacts holds each pair's relative pose at its last narrow phase; restored, the
    engine measures from them; a checkpoint written before they were kept has none, and the
    next step runs a full narrow phase instead of measuring from poses it does not have."""
    engine = compressed_lattice()
    engine.set_wall_velocity(WALL_TOP, (0.0, -2e-5))
    for _ in range(30):
        engine.step()
    state = {name: np.copy(value) for name, value in engine.kept_contacts().items()}
    assert not engine.full_pass_due
    n = engine.broad.n_pairs
    assert state["pair_ref"].shape == (n, 4)
    restored = copy.deepcopy(engine)
    restored.pair_ref[:n] = 0.0
    restored.restore_kept_contacts(state)
    np.testing.assert_array_equal(restored.pair_ref[:n], engine.pair_ref[:n])
    assert not restored.full_pass_due
    del state["pair_ref"]
    older = copy.deepcopy(engine)
    older.restore_kept_contacts(state)
    assert older.full_pass_due
