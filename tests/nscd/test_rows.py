"""The sweep's rows (nscd.interactions): each step copies its interactions into sweep order and
gives their impulses back; broken cohesive interactions leave the rows."""

import numpy as np

from granfrac.nscd.blocks import N_GROUPS
from test_threads import compressed_lattice


def test_rows_hold_the_interactions_in_sweep_order():
    engine = compressed_lattice()
    for _ in range(5):
        engine.step()
    c, nc = engine.contacts, engine.n_contacts
    order = c.order[:nc]
    assert sorted(order) == list(range(nc))
    np.testing.assert_array_equal(c.row_ij[:nc], np.column_stack([c.i[order], c.j[order]]))
    np.testing.assert_array_equal(c.r[order], c.row_r[:nc])
    assert np.abs(c.r[:nc, 0]).max() > 0.0
    b = engine.bond_arrays
    n = engine.bonds.n
    assert b.start[N_GROUPS] == n
    np.testing.assert_array_equal(b.r[b.order], b.row_r[:n])
    np.testing.assert_array_equal(b.row_ij[:n], np.column_stack([b.i[b.order], b.j[b.order]]))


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
    assert not b.r[broken].any() and not b.energy[broken].any()
    assert np.abs(b.r[~broken]).max() > 0.0
