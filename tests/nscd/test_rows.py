"""The sweep's rows (nscd.interactions): each step copies its interactions into sweep order and
gives their impulses back; broken cohesive interactions leave the rows."""

import numpy as np
import pytest

from granfrac.nscd.blocks import N_GROUPS
from granfrac.nscd.bonds import DT_MAX, L0, PI_X, PJ_X, assemble_bonds
from granfrac.nscd.local import apply_row_impulses
from granfrac.nscd.solver import warm_start
from test_threads import compressed_lattice


def test_rows_hold_the_interactions_in_sweep_order():
    engine = compressed_lattice()
    for _ in range(5):
        engine.step()
    c, nc = engine.contacts, engine.n_contacts
    rows = c.start[N_GROUPS]
    order = c.order[:rows]
    # Every contact but the distant ones (contact.distant), each once.
    distant = engine._distant[:nc]
    assert 0 < np.count_nonzero(distant) < nc
    assert sorted(order) == list(np.flatnonzero(~distant))
    np.testing.assert_array_equal(c.row_ij[:rows], np.column_stack([c.i[order], c.j[order]]))
    np.testing.assert_array_equal(c.r[order], c.row_r[:rows])
    assert np.abs(c.r[:nc, 0]).max() > 0.0
    b = engine.bond_arrays
    n = engine.bonds.n
    assert b.start[N_GROUPS] == n
    np.testing.assert_array_equal(b.r[b.order], b.row_r[:n])
    np.testing.assert_array_equal(b.row_ij[:n], np.column_stack([b.i[b.order], b.j[b.order]]))
    constants = np.column_stack([b.point_i, b.point_j, b.l0, b.kn, b.kt, b.cn, b.ct, b.dn_max,
                                 b.dt_max])
    np.testing.assert_array_equal(b.row_const[:n], constants[b.order])
    assert (PI_X, PJ_X, L0, DT_MAX) == (0, 2, 4, 10)  # the columns' order above


def test_broken_interactions_leave_the_rows():
    engine = compressed_lattice()
    engine.step()
    b = engine.bond_arrays
    broken = np.arange(engine.bonds.n) % 7 == 0
    b.broken[broken] = True  # as a restored checkpoint does
    engine.step()
    intact = b.start[N_GROUPS]
    assert intact == engine.bonds.n - broken.sum()
    assert not broken[b.order[:intact]].any()
    assert not b.r[broken].any()
    assert np.abs(b.r[~broken]).max() > 0.0


def assembled_rows(engine):
    """The bond rows that assemble_bonds gives at the engine's present coordinates."""
    b, p = engine.bond_arrays, engine.params
    n = b.start[N_GROUPS]
    frame, law, r = (np.zeros_like(a) for a in (b.row_frame, b.row_law, b.row_r))
    assemble_bonds(n, b.order, b.delta, b.r, engine.q, engine.rot, engine.inv_m, p.dt, p.theta,
                   b.row_ij, b.row_const, frame, law, r)
    return n, frame[:n], law[:n], r[:n]


def test_the_end_of_a_step_prepares_the_next_steps_bond_rows():
    """end_bonds writes the next step's frames and laws: the very bits of an assembly at the
    coordinates it leaves, while the grains move, and after interactions break."""
    engine = compressed_lattice()
    b = engine.bond_arrays
    for step in range(12):
        engine.step()
        if step == 6:
            b.broken[::5] = True  # they leave the rows: the next step groups and assembles
        n, frame, law, r = assembled_rows(engine)
        intact = ~b.broken[b.order[:n]]
        np.testing.assert_array_equal(b.row_frame[:n][intact], frame[intact])
        np.testing.assert_array_equal(b.row_law[:n][intact], law[intact])
        np.testing.assert_array_equal(b.row_r[:n], r)
    assert np.abs(engine.v[: engine.n_bodies]).max() > 0.0
    assert n == engine.bonds.n - np.count_nonzero(b.broken)


@pytest.mark.parametrize("parallel", [False, True])
def test_the_warm_start_by_groups_is_one_pass_in_row_order(parallel):
    """The solver applies the warm-start impulses group by group (the two blocks at once): each
    body still gets them in row order, contacts first, so the velocities are the bits of one
    pass over all the rows."""
    engine = compressed_lattice()
    for _ in range(8):
        engine.step()
    c, b, nc = engine.contacts, engine.bond_arrays, engine.n_contacts
    n = b.start[N_GROUPS]
    assert min(np.diff(c.start)) > 0 and min(np.diff(b.start)) > 0  # every group has rows
    start = engine.v.copy()
    one_pass = start.copy()
    norm2 = apply_row_impulses(c.row_ij, c.row_frame, c.row_r, 0, nc, one_pass, engine.inv_m)
    norm2 += apply_row_impulses(b.row_ij, b.row_frame, b.row_r, 0, n, one_pass, engine.inv_m)
    grouped = start.copy()
    grouped_norm2 = warm_start(c, nc, b, n, grouped, engine.inv_m, True, parallel,
                                np.zeros((N_GROUPS, 3)))
    assert not np.array_equal(one_pass, start)
    np.testing.assert_array_equal(grouped, one_pass)
    assert grouped_norm2 == pytest.approx(norm2, rel=1e-12)  # summed by group
