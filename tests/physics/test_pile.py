"""A small pile of pentagons in a box settles; the walls then carry exactly its weight, with
either stop test of the sweep (nscd.solver: at rest the velocity test's scale is gravity's
velocity over a step)."""

import numpy as np
import pytest

from granfrac.geometry.polygon import bodies_from_shapes, regular_polygon
from granfrac.nscd.engine import Engine, StepParameters
from granfrac.state import box_walls

G = 1.0e-2


@pytest.mark.parametrize("criterion", ["impulse", "velocity"])
def test_pile_settles_and_wall_reactions_equal_the_weight(criterion):
    rng = np.random.default_rng(3)
    n_cols, n_rows = 6, 5
    radius = rng.uniform(0.25, 0.75, n_cols * n_rows)
    k = np.arange(radius.size)
    centres = np.column_stack([(k % n_cols + 0.5) * 1.6, (k // n_cols + 0.5) * 1.6])
    centres += rng.uniform(-0.05, 0.05, centres.shape)
    shapes = [regular_polygon(5, r, a) for r, a in zip(radius, rng.uniform(0, 2 * np.pi, k.size))]
    bodies = bodies_from_shapes(shapes, centres, 0.0)
    walls = box_walls(0.0, n_cols * 1.6, 0.0, n_rows * 1.6 + 1.0)
    engine = Engine(bodies, walls, StepParameters(dt=0.1, gravity=(0.0, -G), tol=1e-9,
                                                  criterion=criterion, max_iter=20000))
    for _ in range(6000):
        stats = engine.step()
    weight = bodies.mass.sum() * G
    assert engine.kinetic_energy() < 1e-10 * weight
    assert stats.converged
    total = engine.wall_forces().sum(axis=0)
    assert total[1] == pytest.approx(weight, rel=1e-4)
    assert abs(total[0]) < 1e-4 * weight
    # The θ-method lets a contact that closes within a step overlap by h (1 - θ) |u_n| at most.
    fall_speed = np.sqrt(2 * G * walls.point[1, 1])
    assert -stats.min_gap < 0.1 * 0.5 * fall_speed
