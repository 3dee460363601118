"""The explicit option of the bonds (DESIGN Appendix A): F = −K Δ − C u at the start of a step.

One step of a single free interaction is compared with the closed form r = −h (K Δ + C u⁻), and
the bodies' velocity changes with r over their masses and inertias; a stretched, undamped bonded
pair then oscillates at ω = sqrt(k / m*), k = 2 kn for its two interactions.
"""

import numpy as np
import pytest

from granfrac.cohesion.parameters import build_bonds
from granfrac.geometry.polygon import bodies_from_shapes
from granfrac.nscd.engine import Engine, StepParameters
from granfrac.state import BondSet
from scenes import no_walls, pentagon


def stretched_pair(shapes, distance, angles, stretch, damping_ratio, sigma_r=0.05):
    """Grains at (0, 0) and (distance, 0) bonded there, then grain 1 moved by ``stretch`` along
    x: both interactions are stretched by that much, and their Δn says so."""
    centres = np.array([[0.0, 0.0], [distance, 0.0]])
    bodies = bodies_from_shapes(list(shapes), centres, np.asarray(angles, dtype=float))
    bonds = build_bonds(np.array([[0, 1]]), bodies.center, bodies.angle, bodies.mass,
                        bodies.radius_eq, 1.0, 0.25, sigma_r, 1.0, damping_ratio)
    bodies.center[1, 0] += stretch
    bonds.delta[:, 0] = stretch
    return bodies, bonds


def first_interaction(bonds: BondSet) -> BondSet:
    """The BondSet of row 0 alone."""
    return BondSet(**{name: value[:1] for name, value in bonds.__dict__.items()})


def world_point(centre, angle, body_point):
    c, s = np.cos(angle), np.sin(angle)
    return centre + np.array([c * body_point[0] - s * body_point[1],
                              s * body_point[0] + c * body_point[1]])


def cross(a, b):
    return a[0] * b[1] - a[1] * b[0]


def test_one_explicit_step_applies_minus_h_k_delta_minus_h_c_u():
    h = 0.05
    bodies, bonds = stretched_pair((pentagon(0.5, 0.3), 0.45), 1.3, (0.4, -0.2), 2e-3, 0.7)
    bonds = first_interaction(bonds)  # one interaction, off the line of centres: it turns both
    bonds.delta[0, 1] = -1.5e-3
    v0 = np.array([[0.01, -0.02, 0.03], [-0.015, 0.005, -0.02]])
    bodies.velocity[:] = v0[:, :2]
    bodies.omega[:] = v0[:, 2]
    # The frame and the start-of-step relative velocity of the two cohesion points.
    p_i = world_point(bodies.center[0], bodies.angle[0], bonds.point_i[0])
    p_j = world_point(bodies.center[1], bodies.angle[1], bonds.point_j[0])
    n = (p_j - p_i) / np.linalg.norm(p_j - p_i)
    t = np.array([-n[1], n[0]])
    r_i, r_j = p_i - bodies.center[0], p_j - bodies.center[1]
    du = (v0[1, :2] + v0[1, 2] * np.array([-r_j[1], r_j[0]])
          - v0[0, :2] - v0[0, 2] * np.array([-r_i[1], r_i[0]]))
    u = np.array([du @ n, du @ t])
    stiffness = np.array([bonds.kn[0], bonds.kt[0]])
    damping = np.array([bonds.cn[0], bonds.ct[0]])
    expected = -h * (stiffness * bonds.delta[0] + damping * u)
    assert np.all(np.abs(h * damping * u) > 0.05 * np.abs(expected))  # both terms count

    engine = Engine(bodies, no_walls(), StepParameters(dt=h, implicit_bonds=False), bonds)
    stats = engine.step()
    assert stats.n_contacts == 0
    np.testing.assert_allclose(engine.bond_arrays.r[0], expected, rtol=1e-12)
    # The velocities change by the impulse P = r_n n + r_t t (+P on j, −P on i).
    impulse = expected[0] * n + expected[1] * t
    dv = engine.v[:2] - v0
    scale = np.abs(impulse).max()
    np.testing.assert_allclose(dv[1, :2] * bodies.mass[1], impulse, rtol=1e-10, atol=1e-14 * scale)
    np.testing.assert_allclose(dv[0, :2] * bodies.mass[0], -impulse, rtol=1e-10,
                               atol=1e-14 * scale)
    np.testing.assert_allclose(dv[:, 2] * bodies.inertia,
                               [-cross(r_i, impulse), cross(r_j, impulse)], rtol=1e-10)


def test_a_stretched_explicit_bond_oscillates_at_the_natural_frequency():
    stretch = 1e-3
    bodies, bonds = stretched_pair((0.5, 0.4), 1.2, (0.0, 0.0), stretch, 0.0)
    m_star = bodies.mass[0] * bodies.mass[1] / bodies.mass.sum()
    omega = np.sqrt(2 * bonds.kn[0] / m_star)
    period = 2 * np.pi / omega
    h = 0.05 / omega  # h ω = 0.05: the scheme's frequency error is O((h ω)²)
    engine = Engine(bodies, no_walls(), StepParameters(dt=h, implicit_bonds=False), bonds)
    n_steps = int(3.3 * period / h)
    delta_n = np.empty(n_steps)
    for k in range(n_steps):
        engine.step()
        delta_n[k] = bonds.delta[0, 0]
    time = h * np.arange(1, n_steps + 1)
    # Zero crossings of Δn, linearly interpolated: half a period apart.
    k = np.flatnonzero(np.sign(delta_n[1:]) != np.sign(delta_n[:-1]))
    crossings = time[k] - delta_n[k] * h / (delta_n[k + 1] - delta_n[k])
    assert len(crossings) >= 6
    # Measured: 3e-4 longer, the scheme's own O((h ω)²) phase error.
    assert 2 * np.mean(np.diff(crossings)) == pytest.approx(period, rel=1e-2)
    # Released at rest: Δn = Δ cos ω t, first zero at T / 4 (the start shifts it by < a step).
    assert crossings[0] == pytest.approx(period / 4, abs=h)
    # Two symmetric interactions: no turn, no shear.
    assert np.abs(engine.v[:2, 2]).max() < 1e-12 * omega
    assert np.abs(bonds.delta[:, 1]).max() < 1e-9 * stretch
    np.testing.assert_allclose(bonds.delta[0], bonds.delta[1], rtol=0, atol=1e-12 * stretch)
    assert not bonds.broken.any()
