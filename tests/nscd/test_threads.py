"""Whole steps give the same bits on one thread or two: narrow phase, assembly, the two-block
sweep, integration, bonds and kept contacts (the engine's parallel kernels write disjoint slots
and its reductions are serial)."""

import numba
import numpy as np
import pytest

from granfrac.cohesion.parameters import build_bonds
from granfrac.geometry.polygon import bodies_from_shapes, regular_polygon
from granfrac.nscd.engine import Engine, StepParameters
from granfrac.nscd.solver import PARALLEL_SWEEP_SIZE
from granfrac.state import WALL_TOP, box_walls

SIDE = 40


def compressed_lattice() -> Engine:
    """SIDE × SIDE grains (pentagons and discs of unit size, a little apart and turned at
    random) in a box whose top wall comes down; each grain bonded to its right neighbour."""
    rng = np.random.default_rng(3)
    k = np.arange(SIDE * SIDE)
    centre = np.column_stack([k % SIDE + 0.5, k // SIDE + 0.5]) * 1.02
    centre += rng.uniform(-0.005, 0.005, centre.shape)
    shapes = [0.5 if m % 4 == 0 else regular_polygon(5, 0.52, rng.uniform(0, 2 * np.pi))
              for m in k]
    bodies = bodies_from_shapes(shapes, centre, 0.0)
    pairs = np.array([(m, m + 1) for m in k if (m + 1) % SIDE])
    bonds = build_bonds(pairs, bodies.center, bodies.angle, bodies.mass, bodies.radius_eq,
                        1.0, 0.25, 5e-3, 1.0, 1.0)
    walls = box_walls(0.0, SIDE * 1.02, 0.0, SIDE * 1.02)
    engine = Engine(bodies, walls, StepParameters(dt=0.1, tol=1e-6, max_iter=200,
                                                  gravity=(0.0, -1e-4)), bonds)
    engine.set_wall_velocity(WALL_TOP, (0.0, -5e-4))
    return engine


def run(threads: int, steps: int = 40):
    previous = numba.get_num_threads()
    numba.set_num_threads(threads)
    try:
        engine = compressed_lattice()
        stats = [engine.step() for _ in range(steps)]
    finally:
        numba.set_num_threads(previous)
    return engine, stats


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs two Numba threads")
def test_whole_steps_give_the_same_bits_on_one_thread_or_two():
    one, stats_one = run(1)
    two, stats_two = run(2)
    assert stats_one[-1].n_contacts + one.bonds.n >= PARALLEL_SWEEP_SIZE  # two-thread sweeps
    assert one.n_full_passes < len(stats_one)  # the kept contacts were used too
    n = stats_one[-1].n_contacts + one.bonds.n
    assert any(s.updates < s.iterations * n for s in stats_one)  # and local sweeps
    assert stats_one == stats_two
    np.testing.assert_array_equal(one.q, two.q)
    np.testing.assert_array_equal(one.v, two.v)
    nc = one.n_contacts
    for name in ("r", "gap", "normal", "point"):
        np.testing.assert_array_equal(getattr(one.contacts, name)[:nc],
                                      getattr(two.contacts, name)[:nc], err_msg=name)
    np.testing.assert_array_equal(one.bond_arrays.r, two.bond_arrays.r)
    np.testing.assert_array_equal(one.bonds.delta, two.bonds.delta)
    assert one.energy == two.energy and one.energy["elastic_energy"] > 0.0  # summed by slices
    assert np.abs(one.contacts.r[:nc, 0]).max() > 0.0  # the contacts did push
