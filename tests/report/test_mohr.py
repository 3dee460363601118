"""The Mohr–Coulomb envelope fitted to constructed circles: exact c and φ_f."""

import numpy as np
import pytest

from granfrac.report.mohr import fit_envelope


def tangent_circles(cohesion: float, phi: float, centres) -> tuple[np.ndarray, np.ndarray]:
    """(σ3, σ1) of circles centred at ``centres`` and tangent to τ = c + σ tan φ: the distance
    from (p, 0) to the line is (c + p tan φ) cos φ = c cos φ + p sin φ, the radius."""
    p = np.asarray(centres, dtype=float)
    r = cohesion * np.cos(phi) + p * np.sin(phi)
    return p - r, p + r


@pytest.mark.parametrize("cohesion, phi_deg", [(2e-3, 30.0), (5e-4, 12.0), (1.0, 45.0)])
def test_circles_tangent_to_an_envelope_give_it_back(cohesion, phi_deg):
    phi = np.radians(phi_deg)
    sigma_3, sigma_1 = tangent_circles(cohesion, phi, cohesion * np.array([2.0, 3.5, 5.0, 8.0]))
    envelope = fit_envelope(sigma_3, sigma_1)
    assert envelope.cohesion == pytest.approx(cohesion, rel=1e-9)
    assert envelope.friction_angle == pytest.approx(phi, rel=1e-9)
    assert envelope.r2 == pytest.approx(1.0, abs=1e-12)
    assert envelope.summary()["friction_angle_deg"] == pytest.approx(phi_deg, rel=1e-9)


def test_a_uniaxial_circle_fixes_the_intercept():
    """σ3 = 0: σ1 = UCS = 2 c cos φ / (1 − sin φ)."""
    c, phi = 3e-3, np.radians(25.0)
    ucs = 2 * c * np.cos(phi) / (1 - np.sin(phi))
    s3, s1 = tangent_circles(c, phi, [ucs / 2, 0.02])
    assert s3[0] == pytest.approx(0.0, abs=1e-15)
    envelope = fit_envelope(s3, s1)
    assert envelope.sigma_c == pytest.approx(ucs, rel=1e-9)
    assert envelope.r2 is None  # two circles: any two fit


def test_scattered_circles_lower_r2_and_refusals():
    c, phi = 1e-3, np.radians(20.0)
    s3, s1 = tangent_circles(c, phi, [0.002, 0.004, 0.006, 0.008])
    noisy = s1 * np.array([1.03, 0.97, 1.02, 0.99])
    assert 0.9 < fit_envelope(s3, noisy).r2 < 1.0
    with pytest.raises(ValueError, match="two confining stresses"):
        fit_envelope([1e-3, 1e-3], [5e-3, 6e-3])
    with pytest.raises(ValueError, match="does not grow"):
        fit_envelope([0.0, 1e-3, 2e-3], [5e-3, 5e-3, 5.5e-3])
