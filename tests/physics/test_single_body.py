"""One grain against closed forms: free fall, rest on a wall, incline, restitution."""

import numpy as np
import pytest

from scenes import engine, flat_pentagon_height, floor, no_walls, pentagon

G = 1.0e-2
SHAPES = {"disc": 0.5, "pentagon": pentagon(0.5)}
REST_HEIGHT = {"disc": 0.5, "pentagon": flat_pentagon_height(0.5)}


@pytest.mark.parametrize("shape", ["disc", "pentagon"])
def test_free_fall_is_exact_with_theta_half(shape):
    """θ = ½: v⁺ = v - g h and q⁺ = q + h (v + v⁺)/2 give the exact parabola at every step."""
    e = engine([SHAPES[shape]], [[0.0, 10.0]], no_walls(), gravity=(0.0, -G), dt=0.1)
    e.v[0, :2] = (0.3, 0.2)
    for n in range(1, 201):
        e.step()
        t = n * 0.1
        assert e.q[0, 1] == pytest.approx(10.0 + 0.2 * t - 0.5 * G * t * t, rel=1e-13, abs=1e-13)
        assert e.q[0, 0] == pytest.approx(0.3 * t, rel=1e-13)
        assert e.v[0, 1] == pytest.approx(0.2 - G * t, rel=1e-12, abs=1e-15)
    assert e.q[0, 2] == 0.0


@pytest.mark.parametrize("shape", ["disc", "pentagon"])
def test_rest_on_a_wall(shape):
    """Reaction = weight, no drift over 10 000 steps, no interpenetration."""
    y0 = REST_HEIGHT[shape]
    e = engine([SHAPES[shape]], [[0.0, y0]], floor(), gravity=(0.0, -G), dt=0.1, tol=1e-10)
    weight = e.mass[0] * G
    for _ in range(10_000):
        stats = e.step()
    assert e.wall_normal_forces()[0] == pytest.approx(weight, rel=1e-6)
    assert abs(e.q[0, 1] - y0) < 1e-10
    assert abs(e.q[0, 0]) < 1e-10 and abs(e.q[0, 2]) < 1e-10
    assert stats.min_gap > -1e-4


def _incline(alpha: float, mu: float, steps: int):
    """A flat-lying pentagon under gravity tilted by alpha; returns the engine after steps."""
    g = (G * np.sin(alpha), -G * np.cos(alpha))
    e = engine([pentagon(0.5)], [[0.0, flat_pentagon_height(0.5)]], floor(), gravity=g,
               dt=0.1, mu_pw=mu, tol=1e-10)
    for _ in range(steps):
        e.step()
    return e


def test_incline_sticks_below_the_friction_angle():
    alpha, mu = np.radians(20.0), 0.5  # tan 20° = 0.36 < 0.5
    e = _incline(alpha, mu, 2000)
    assert abs(e.v[0, 0]) < 1e-12 and abs(e.q[0, 0]) < 1e-10
    assert abs(e.q[0, 2]) < 1e-10


def test_incline_slides_with_coulomb_acceleration():
    alpha, mu = np.radians(30.0), 0.5  # tan 30° = 0.58 > 0.5
    steps = 2000
    e = _incline(alpha, mu, steps)
    a = G * (np.sin(alpha) - mu * np.cos(alpha))
    t = steps * 0.1
    assert e.v[0, 0] == pytest.approx(a * t, rel=1e-2)
    assert e.q[0, 0] == pytest.approx(0.5 * a * t * t, rel=1e-2)
    assert abs(e.q[0, 2]) < 1e-6  # it slides flat, it does not tip


def _drop(restitution: float, steps: int):
    e = engine([0.5], [[0.0, 2.0]], floor(), gravity=(0.0, -G), dt=0.1,
               restitution=restitution, mu_pw=0.0)
    heights = []
    for _ in range(steps):
        e.step()
        heights.append(e.q[0, 1])
    return e, np.array(heights)


def test_elastic_rebound_reaches_the_drop_height():
    """e = 1: the disc bounces back to its height (apex sampled at the steps: g h²/8 off)."""
    fall = np.sqrt(2 * 1.5 / G)  # time to reach the wall
    e, y = _drop(1.0, int(3 * fall / 0.1))
    bounce = int(1.2 * fall / 0.1)
    apex = y[bounce:].max()
    assert apex == pytest.approx(2.0, rel=1e-2)
    assert y.min() > 0.5 - 0.1 * np.sqrt(2 * G * 1.5)  # overlap at most h |v|


def test_inelastic_impact_stays_on_the_wall():
    fall = np.sqrt(2 * 1.5 / G)
    e, y = _drop(0.0, int(3 * fall / 0.1))
    after = y[int(1.2 * fall / 0.1):]
    assert np.ptp(after) < 1e-12
    assert abs(e.v[0, 1]) < 1e-12
    assert 0.5 - after[-1] < 0.05 * 0.1 * np.sqrt(2 * G * 1.5) * 10  # overlap ≤ h(1-θ)|v|


@pytest.mark.parametrize("gap_share", [0.25, 0.6, 0.9])
def test_elastic_shock_reverses_the_velocity_without_overlap(gap_share):
    """e = 1, no gravity: a disc that free flight would bring past the wall within the step
    (gap = share × h |u|) rebounds at once with the opposite velocity, and the end-of-step gap
    equals the starting one (θ = ½), so it never overlaps, whichever half of the step it hits."""
    h, u = 0.1, 0.2
    gap = gap_share * h * u
    e = engine([0.5], [[0.0, 0.5 + gap]], floor(), dt=h, restitution=1.0, mu_pw=0.0)
    e.v[0, 1] = -u
    e.step()
    assert e.v[0, 1] == pytest.approx(u, rel=1e-12)
    assert e.q[0, 1] - 0.5 == pytest.approx(gap, abs=1e-15)


def test_elastic_chain_of_three_conserves_energy_and_momentum():
    """e = 1: a disc hits two touching discs at rest (the Newton cradle's simultaneous case).
    The sweep's answer conserves momentum, and kinetic energy to the solver tolerance; the
    positions never overlap."""
    u = 0.1
    e = engine([0.5, 0.5, 0.5], [[0.0, 0.0], [1.0 + 0.5 * 0.1 * u, 0.0], [2.0 + 0.5 * 0.1 * u,
               0.0]], no_walls(), dt=0.1, restitution=1.0, mu_pp=0.0, tol=1e-12)
    e.v[0, 0] = u
    energy = e.kinetic_energy()
    for _ in range(50):
        stats = e.step()
        assert stats.min_gap > -1e-12
    assert np.sum(e.v[:3, 0] * e.mass) == pytest.approx(e.mass[0] * u, rel=1e-9)
    assert e.kinetic_energy() == pytest.approx(energy, rel=1e-6)
