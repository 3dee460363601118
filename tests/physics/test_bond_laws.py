"""One bonded pair against the exact spring laws of §2.2 (DESIGN §3, Appendix A).

Both grains are made kinematic (zero inverse mass: their motion is imposed), so the implicit
law r = -h K Δ - A u with A = h (h θ K + C) holds exactly and the impulses can be compared with
closed forms to round-off.
"""

import numpy as np
import pytest

from granfrac.cohesion.parameters import build_bonds
from granfrac.config import Config
from granfrac.errors import ConfigError
from granfrac.stages.load import check_explicit_stability
from granfrac.geometry.polygon import bodies_from_shapes
from granfrac.nscd.engine import Engine, StepParameters
from scenes import no_walls, pentagon

H = 0.1
THETA = 0.5
SIGMA_R = 5e-3


def bonded_pair(shapes=(0.5, 0.5), distance=1.0, stiffness_factor=1.0):
    """Two grains at (0, 0) and (distance, 0) joined by one pair of cohesive interactions."""
    bodies = bodies_from_shapes(list(shapes), np.array([[0.0, 0.0], [distance, 0.0]]), 0.0)
    bonds = build_bonds(np.array([[0, 1]]), bodies.center, bodies.angle, bodies.mass,
                        bodies.radius_eq, 1.0, 0.25, SIGMA_R, 1.0, 1.0)
    bonds.kn *= stiffness_factor
    bonds.kt *= stiffness_factor
    params = StepParameters(dt=H, theta=THETA, tol=1e-12)
    return Engine(bodies, no_walls(), params, bonds)


def kinematic(e, velocity_j):
    """Impose the motion: grain 0 fixed, grain 1 at velocity (vx, vy, ω)."""
    e.inv_m[:] = 0.0
    e.v[0] = 0.0
    e.v[1] = velocity_j


def test_normal_force_and_tensile_breakage():
    e = bonded_pair()
    V = 1e-4
    kinematic(e, (V, 0.0, 0.0))
    b = e.bonds
    kn, cn, dn_max = b.kn[0], b.cn[0], b.dn_max[0]
    assert dn_max == pytest.approx(b.l0[0] * SIGMA_R)
    broke_at = None
    for n in range(1, 2000):
        delta_start = b.delta[:, 0].copy()
        e.step()
        for k in range(2):
            if not b.broken[k] or broke_at is None:
                expected = -H * kn * delta_start[k] - H * (H * THETA * kn + cn) * V
                assert e.bond_arrays.r[k, 0] == pytest.approx(expected, rel=1e-10, abs=1e-16)
                assert e.bond_arrays.r[k, 1] == pytest.approx(0.0, abs=1e-15)
        if b.broken.any():
            broke_at = n
            break
    # Δn = n h V after n steps; it breaks at the first step where Δn > Δn_max.
    assert b.broken.all()
    first = int(np.floor(dn_max / (H * V))) + 1
    assert broke_at in (first, first + 1)
    assert b.delta[0, 0] > dn_max >= b.delta[0, 0] - 1.01 * H * V


def test_shear_force_and_shear_breakage():
    e = bonded_pair()
    V = 1e-4
    kinematic(e, (0.0, V, 0.0))
    b = e.bonds
    kt, ct, dt_max = b.kt[0], b.ct[0], b.dt_max[0]
    assert b.kn[0] / kt == pytest.approx(2 * 1.25)
    for n in range(1, 2000):
        dt_start = b.delta[:, 1].copy()
        e.step()
        if b.broken.any():
            break
        # Tangential law; the frame turns by Δt / l0 (5e-3 at most), hence the tolerance.
        expected = -H * kt * dt_start - H * (H * THETA * kt + ct) * V
        np.testing.assert_allclose(e.bond_arrays.r[:, 1], expected, rtol=1e-4)
    assert b.broken.all()
    assert abs(b.delta[0, 1]) > dt_max
    assert abs(b.delta[0, 1]) - H * V * 1.01 <= dt_max
    assert n == pytest.approx(dt_max / (H * V), abs=2)


def test_resisting_torque_of_a_small_relative_rotation():
    """Turning grain j by θ stretches one interaction by R θ and shortens the other by R θ:
    torque 2 kn R² θ (R = r_min, the points at ±R from the centres)."""
    e = bonded_pair(shapes=(pentagon(0.5, 0.3), pentagon(0.5, 1.1)), distance=1.2)
    kinematic(e, (0.0, 0.0, 0.0))
    theta = 1e-4
    e.q[1, 2] += theta
    e.step()  # measures Δ at the turned position
    e.step()  # r = -h K Δ with u = 0
    b = e.bond_arrays
    # The frame of each interaction at these (unchanged) coordinates: normal and lever arm on j.
    lever_i, lever_j = (np.array([[np.cos(e.q[k, 2]), -np.sin(e.q[k, 2])],
                                  [np.sin(e.q[k, 2]), np.cos(e.q[k, 2])]]) @ points.T
                        for k, points in ((0, b.point_i), (1, b.point_j)))
    span = (e.q[1, :2] + lever_j.T) - (e.q[0, :2] + lever_i.T)
    normal = span / np.linalg.norm(span, axis=1)[:, None]
    fx = (b.r[:, 0] * normal[:, 0] - b.r[:, 1] * normal[:, 1]) / H
    fy = (b.r[:, 0] * normal[:, 1] + b.r[:, 1] * normal[:, 0]) / H
    torque_j = np.sum(lever_j[0] * fy - lever_j[1] * fx)
    R = np.linalg.norm(b.point_j[0])
    assert R == pytest.approx(e.radius_eq.min())
    assert torque_j == pytest.approx(-2 * b.kn[0] * R**2 * theta, rel=1e-2)
    # The two interactions are stretched by ∓ R θ.
    np.testing.assert_allclose(np.sort(b.delta[:, 0]), [-R * theta, R * theta], rtol=1e-3)


def test_one_broken_interaction_leaves_the_other_working():
    e = bonded_pair()
    V = 1e-4
    kinematic(e, (V, 0.0, 0.0))
    b = e.bonds
    b.broken[0] = True
    e.step()
    e.step()
    assert e.bond_arrays.r[0, 0] == 0.0
    assert e.bond_arrays.r[1, 0] < 0.0  # the other one still pulls j back
    while not b.broken[1]:
        e.step()
    assert b.delta[1, 0] > b.dn_max[1]


def test_fully_broken_pair_only_touches_through_contact():
    """Two pentagons whose interactions are all broken: no force apart, contact when pressed."""
    e = bonded_pair(shapes=(pentagon(0.5, np.pi), pentagon(0.5, 0.0)), distance=0.9)  # faces 0.09 apart
    b = e.bonds
    b.broken[:] = True
    e.v[1] = (1e-3, 0.0, 0.0)  # moving apart: nothing holds it
    for _ in range(10):
        e.step()
    assert e.v[1, 0] == pytest.approx(1e-3, rel=1e-12)
    e.v[1] = (-1e-2, 0.0, 0.0)  # pressed together: the contact stops the approach
    for _ in range(200):
        stats = e.step()
    assert stats.n_contacts >= 1
    assert stats.min_gap > -2e-3
    assert np.all(e.bond_arrays.r == 0.0)


def test_stiff_bonds_stay_bounded_with_the_implicit_scheme():
    """Bonds 10⁴ times stiffer than the defaults at dt = 0.1 (h ω ≈ 15): bounded, damped."""
    e = bonded_pair(stiffness_factor=1e4)
    e.v[1] = (1e-3, 2e-3, 0.05)
    energy0 = e.kinetic_energy()
    energies = []
    for _ in range(2000):
        e.step()
        energies.append(e.kinetic_energy())
    energies = np.array(energies)
    assert np.all(np.isfinite(energies)) and np.all(np.isfinite(e.q))
    assert energies.max() <= energy0 * (1 + 1e-9)
    assert not e.bonds.broken.any()


def test_explicit_option_refuses_stiff_bonds_and_accepts_the_defaults():
    e = bonded_pair(stiffness_factor=1e4)
    config = Config.model_validate({"name": "x", "cohesion": {"integration": "explicit"}})
    with pytest.raises(ConfigError, match=r"ω_max = .* use time.dt <= "):
        check_explicit_stability(config, e)
    check_explicit_stability(config, bonded_pair())  # h ω ≈ 0.1: allowed
