"""Local sweeps (solver.local_level, nscd.solver): after a full sweep that leaves few bodies
moving, the sweeps visit only the interactions of the bodies marked by the sweep before; only a
full sweep may stop the solve, so the stop test means what it means without them."""

import numpy as np

from granfrac.nscd.blocks import N_GROUPS
from granfrac.nscd.solver import FULL_FIRST
from granfrac.state import WALL_TOP
from test_threads import compressed_lattice

WARMUP = 12


def burst(local_level: float, tol: float = 1e-6):
    """The compressed lattice of test_threads after WARMUP steps, its top wall stopped and the
    bonds of its lower-left corner broken (a burst of breakage in one place), then one step
    solved with ``local_level``; return the engine and that step's stats."""
    engine = compressed_lattice()
    for _ in range(WARMUP):
        engine.step()
    engine.set_wall_velocity(WALL_TOP, (0.0, 0.0))
    engine.step()
    b = engine.bond_arrays
    corner = (engine.q[b.i, 0] < 8.0) & (engine.q[b.i, 1] < 8.0)
    b.broken[corner] = True
    engine.params.local_level = local_level
    engine.params.tol = tol
    return engine, engine.step()


def interactions(engine) -> int:
    """The rows a full sweep visits: the intact cohesive interactions and the contacts but the
    distant ones (contact.distant)."""
    return engine.contacts.start[N_GROUPS] + engine.bond_arrays.start[N_GROUPS]


def test_without_local_sweeps_every_sweep_visits_every_interaction():
    engine, stats = burst(local_level=0.0)
    assert stats.converged and stats.iterations > 3
    assert stats.updates == stats.iterations * interactions(engine)


def test_a_burst_is_swept_where_it_happens_to_the_same_answer():
    """The bonds broken in one corner of a sample at rest: after the first FULL_FIRST full
    sweeps the local ones visit that corner (measured: 5% of the interactions a local sweep, the
    whole solve 48% of the full sweeps' updates), and the velocities are those of full sweeps
    within the tolerance. Both solves stop on a full sweep that changed the impulses by at most
    tol = 1e-6 of their norm; the velocities of both lie within tol of their largest value from a
    solve to 1e-12 (measured: full sweeps 1.0e-7, local 4.3e-8)."""
    full, full_stats = burst(local_level=0.0)
    local, local_stats = burst(local_level=3.0)
    exact, exact_stats = burst(local_level=0.0, tol=1e-12)
    n = interactions(local)
    assert local_stats.converged and full_stats.converged and exact_stats.converged
    # The first FULL_FIRST sweeps and the last are full; the local ones between them.
    n_local = local_stats.iterations - FULL_FIRST - 1
    assert n_local > 0
    assert local_stats.updates - (FULL_FIRST + 1) * n < 0.1 * n * n_local
    assert local_stats.updates < 0.6 * full_stats.updates
    nb = exact.n_bodies
    scale = np.abs(exact.v[:nb]).max()
    for engine in (full, local):
        assert np.abs(engine.v[:nb] - exact.v[:nb]).max() <= 1e-6 * scale


def test_a_step_that_the_first_full_sweeps_solve_is_swept_in_full():
    """Local sweeps start after FULL_FIRST full sweeps: a step that they solve (the compressed
    lattice at tol = 1e-2: three sweeps, as most of a linear branch's steps take) visits every
    interaction at every sweep, as without local sweeps."""
    engine = compressed_lattice()
    for _ in range(WARMUP):
        engine.step()
    engine.params.tol = 1e-2
    assert engine.params.local_level > 0.0
    for _ in range(3):
        stats = engine.step()
        assert stats.converged and 1 < stats.iterations <= FULL_FIRST
        assert stats.updates == stats.iterations * interactions(engine)
