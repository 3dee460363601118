"""The affine estimate of the network's modulus against the triangular lattice's closed form."""

from __future__ import annotations

import numpy as np
import pytest

from granfrac.cohesion.affine import affine_modulus, affine_stiffness

SPACING = 1.3
# One site of a triangular lattice and its three forward neighbours: the three bonds per site of
# the infinite lattice, over the area of one site.
CENTER = SPACING * np.array([[0.0, 0.0], [1.0, 0.0], [0.5, np.sqrt(3) / 2], [-0.5, np.sqrt(3) / 2]])
I, J = np.zeros(3, dtype=np.int64), np.array([1, 2, 3])
SITE_AREA = np.sqrt(3) / 2 * SPACING**2


def test_central_springs_on_a_triangular_lattice():
    """E = 2k/√3 and Poisson's ratio 1/3, whatever the spacing."""
    k = np.full(3, 0.7)
    assert affine_modulus(I, J, k, 0 * k, CENTER, SITE_AREA) == pytest.approx(2 * 0.7 / np.sqrt(3),
                                                                             rel=1e-12)
    c = affine_stiffness(I, J, k, 0 * k, CENTER, SITE_AREA)
    assert c[0, 1] / c[1, 1] == pytest.approx(1 / 3, rel=1e-12)


def test_tangential_springs_add_their_share():
    """With kt: C_xx = C_yy = (2/√3)(9 kn + 3 kt)/8, C_xy = (2/√3)(3 kn − 3 kt)/8."""
    kn, kt = 1.0, 0.4
    c11 = 2 / np.sqrt(3) * (9 * kn + 3 * kt) / 8
    c12 = 2 / np.sqrt(3) * (3 * kn - 3 * kt) / 8
    got = affine_modulus(I, J, np.full(3, kn), np.full(3, kt), CENTER, SITE_AREA)
    assert got == pytest.approx(c11 - c12**2 / c11, rel=1e-12)


def test_isotropic_in_the_plane():
    """The lattice turned by any angle gives the same modulus."""
    k = np.ones(3)
    ref = affine_modulus(I, J, k, 0.4 * k, CENTER, SITE_AREA)
    for angle in np.linspace(0.1, 3.0, 5):
        rot = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
        got = affine_modulus(I, J, k, 0.4 * k, CENTER @ rot.T, SITE_AREA)
        assert got == pytest.approx(ref, rel=1e-12)
