"""Cohesion points and spring–damper parameters of the bonded pairs (DESIGN §3, paper §2.2)."""

from __future__ import annotations

import numpy as np
import pytest

from granfrac.cohesion.parameters import (
    build_bonds,
    mean_coordination,
    paste_section,
    shear_strength,
)
from granfrac.errors import GeometryError

E, NU, SIGMA_R = 2.0, 0.25, 5e-3


def rotate(vectors: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Body-frame vectors (B, 2) to the world frame of bodies at ``angle`` (B,)."""
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([c * vectors[:, 0] - s * vectors[:, 1], s * vectors[:, 0] + c * vectors[:, 1]],
                    axis=1)


@pytest.fixture
def one_pair():
    """Grain 0 at (1, 2), r = 0.4, m = 0.5, angle 0.7; grain 1 at (4, 6), r = 0.6, m = 1.5,
    angle -2.1: centre distance 5, e = (0.6, 0.8), p = (-0.8, 0.6)."""
    center = np.array([[1.0, 2.0], [4.0, 6.0]])
    angle = np.array([0.7, -2.1])
    mass = np.array([0.5, 1.5])
    radius = np.array([0.4, 0.6])
    bonds = build_bonds(np.array([[0, 1]]), center, angle, mass, radius, E=E, nu=NU,
                        sigma_r=SIGMA_R, R_over_r=1.5, damping_ratio=1.0)
    return bonds, center, angle, mass, radius


def test_two_interactions_per_pair_with_the_closed_form_values(one_pair):
    bonds, *_ = one_pair
    assert bonds.n == 2
    np.testing.assert_array_equal(bonds.i, [0, 0])
    np.testing.assert_array_equal(bonds.j, [1, 1])
    np.testing.assert_array_equal(bonds.pair, [0, 0])
    # l0 = 5, S = r_min = 0.4, kn = E S / l0 = 0.16, kt = kn / (2 (1 + ν)) = 0.064.
    np.testing.assert_allclose(bonds.l0, 5.0, rtol=1e-15)
    np.testing.assert_allclose(bonds.S, 0.4, rtol=1e-15)
    np.testing.assert_allclose(bonds.kn, 0.16, rtol=1e-14)
    np.testing.assert_allclose(bonds.kt, 0.064, rtol=1e-14)
    np.testing.assert_allclose(bonds.kn / bonds.kt, 2.0 * (1.0 + NU), rtol=1e-14)
    # Damping ratio 1: critical, 2 sqrt(k m*) with m* = 0.5 · 1.5 / 2 = 0.375.
    np.testing.assert_allclose(bonds.cn, 2.0 * np.sqrt(0.16 * 0.375), rtol=1e-14)
    np.testing.assert_allclose(bonds.ct, 2.0 * np.sqrt(0.064 * 0.375), rtol=1e-14)
    # Both thresholds are l0 σr / E = 0.0125 (Eqs. (8)–(10)).
    np.testing.assert_allclose(bonds.dn_max, 5.0 * SIGMA_R / E, rtol=1e-14)
    np.testing.assert_allclose(bonds.dt_max, 5.0 * SIGMA_R / E, rtol=1e-14)
    # Set up undeformed and intact.
    np.testing.assert_array_equal(bonds.delta, np.zeros((2, 2)))
    np.testing.assert_array_equal(bonds.broken, [False, False])


def test_points_in_body_frames_map_back_to_centre_plus_minus_R_p(one_pair):
    bonds, center, angle, _, _ = one_pair
    p = np.array([-0.8, 0.6])
    R = 1.5 * 0.4  # R_over_r × the smaller radius
    world_i = center[bonds.i] + rotate(bonds.point_i, angle[bonds.i])
    world_j = center[bonds.j] + rotate(bonds.point_j, angle[bonds.j])
    np.testing.assert_allclose(world_i, [center[0] + R * p, center[0] - R * p], atol=1e-14)
    np.testing.assert_allclose(world_j, [center[1] + R * p, center[1] - R * p], atol=1e-14)
    # Facing points are l0 apart along n = e, so l0 is the centre distance.
    n = (world_j - world_i) / bonds.l0[:, None]
    np.testing.assert_allclose(n, [[0.6, 0.8], [0.6, 0.8]], atol=1e-14)
    # The rotation is not the identity: body-frame points differ from world offsets.
    assert np.abs(bonds.point_i - (world_i - center[0])).max() > 0.1


def test_many_pairs_rows_follow_the_pair_order():
    rng = np.random.default_rng(0)
    n = 40
    center = rng.uniform(0.0, 10.0, (n, 2))
    angle = rng.uniform(-np.pi, np.pi, n)
    mass = rng.uniform(0.5, 2.0, n)
    radius = rng.uniform(0.25, 0.75, n)
    pairs = np.array([[0, 1], [0, 5], [3, 7], [12, 39]])
    bonds = build_bonds(pairs, center, angle, mass, radius, E=1.0, nu=0.3, sigma_r=1e-2,
                        R_over_r=1.0, damping_ratio=0.5)
    np.testing.assert_array_equal(bonds.pair, [0, 0, 1, 1, 2, 2, 3, 3])
    np.testing.assert_array_equal(bonds.i, np.repeat(pairs[:, 0], 2))
    np.testing.assert_array_equal(bonds.j, np.repeat(pairs[:, 1], 2))
    distance = np.linalg.norm(center[pairs[:, 1]] - center[pairs[:, 0]], axis=1)
    np.testing.assert_allclose(bonds.l0, np.repeat(distance, 2), rtol=1e-14)
    r_min = np.minimum(radius[pairs[:, 0]], radius[pairs[:, 1]])
    np.testing.assert_allclose(bonds.S, np.repeat(r_min, 2), rtol=1e-15)
    m_star = np.repeat(mass[pairs[:, 0]] * mass[pairs[:, 1]] / mass[pairs].sum(axis=1), 2)
    np.testing.assert_allclose(bonds.cn, 0.5 * 2.0 * np.sqrt(bonds.kn * m_star), rtol=1e-14)
    # Rows 2p and 2p + 1 sit on opposite sides: their points are mirror images about the centre.
    world_i = rotate(bonds.point_i, angle[bonds.i])
    np.testing.assert_allclose(world_i[0::2], -world_i[1::2], atol=1e-14)
    np.testing.assert_allclose(np.linalg.norm(world_i, axis=1), np.repeat(r_min, 2), rtol=1e-13)
    assert mean_coordination(bonds, n) == pytest.approx(2 * 4 / 40, abs=1e-15)


def test_paste_section_is_the_smaller_radius_in_2d():
    np.testing.assert_array_equal(paste_section(np.array([0.25, 0.5, 0.75])), [0.25, 0.5, 0.75])


def test_shear_strength_makes_the_thresholds_equal():
    assert shear_strength(5e-3, 0.25) == pytest.approx(2e-3, rel=1e-15)  # DESIGN §2


def test_refuses_bonded_grains_with_the_same_centre():
    center = np.array([[0.0, 0.0], [0.0, 0.0]])
    with pytest.raises(GeometryError, match="same centre"):
        build_bonds(np.array([[0, 1]]), center, np.zeros(2), np.ones(2), np.full(2, 0.5),
                    E=1.0, nu=0.25, sigma_r=5e-3, R_over_r=1.0, damping_ratio=1.0)
