"""Narrow phases of some pairs only (contact.persist): the pairs of the rows that have moved are
collided again, the others keep their points; against a full narrow phase at the same
coordinates."""

import copy
from collections import defaultdict

import numpy as np

from granfrac.contact.persist import mark_moved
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
    the pairs of the moved grains give the very same points, the others their kept points,
    off by less than the motion allowed between two narrow phases (refresh_distance) and with
    a point wherever the full narrow phase finds one touching. Both ways of a partial pass are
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
            in_place.add(copy.deepcopy(engine)._refresh_in_place())
            partial._step_contacts()  # what the step would start from
            full.detect()
            assert not partial.refresh.all() and partial.refresh[thrown].any()
            kept, fresh = points_by_pair(partial), points_by_pair(full)
            for pair in kept.keys() | fresh.keys():
                a, b = kept.get(pair, []), fresh.get(pair, [])
                if partial.refresh[pair[0]] or partial.refresh[pair[1]]:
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
            if not packed._refresh_in_place():
                packed._remember_contacts()
                packed._pack_refreshed()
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
