"""The Mohr–Coulomb envelope of a set of compression tests at failure.

Each test at its peak is a Mohr circle (σ3, σ1), compression positive. The envelope
τ = c + σ tan φ_f touches every circle when σ1 = σ_c + K σ3 with

    K = (1 + sin φ_f) / (1 − sin φ_f),    σ_c = 2 c cos φ_f / (1 − sin φ_f) = 2 c √K

(Jaeger, Cook & Zimmerman, Fundamentals of Rock Mechanics, 4th ed., §4.6), so the envelope is
the least-squares line of σ1 against σ3: its slope gives φ_f = asin((K − 1)/(K + 1)), its
intercept σ_c gives c = σ_c / (2 √K), and R² is that of the line (1 for circles that one
envelope touches exactly).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np


@dataclass(frozen=True)
class Envelope:
    """A fitted Mohr–Coulomb envelope: cohesion c (in E), friction angle φ_f (rad), the line
    σ1 = sigma_c + K σ3 it comes from and that line's R² (None for two circles: any two fit)."""

    cohesion: float
    friction_angle: float
    K: float
    sigma_c: float
    r2: float | None
    n_circles: int

    def summary(self) -> dict:
        """calibration.json's ``mohr_coulomb``; the angle also in degrees."""
        return {**asdict(self), "friction_angle_deg": float(np.degrees(self.friction_angle))}


def fit_envelope(sigma_3, sigma_1) -> Envelope:
    """The envelope of the circles (σ3_k, σ1_k), k = 1..n, n >= 2 with two distinct σ3.

    ValueError if fewer than two distinct σ3 are given or the line gives K <= 1 (a strength
    that does not grow with confinement has no positive friction angle).
    """
    s3 = np.asarray(sigma_3, dtype=np.float64)
    s1 = np.asarray(sigma_1, dtype=np.float64)
    if s3.size != s1.size or np.unique(s3).size < 2:
        raise ValueError("the envelope needs circles at two confining stresses at least")
    K, sigma_c = np.polyfit(s3, s1, 1)
    if K <= 1.0:
        raise ValueError(f"the strength does not grow with confinement (dσ1/dσ3 = {K:.3g} "
                         "<= 1): no Mohr–Coulomb friction angle")
    residual = s1 - (K * s3 + sigma_c)
    ss_tot = float(np.sum((s1 - s1.mean()) ** 2))
    r2 = None if s3.size < 3 else 1.0 - float(np.sum(residual**2)) / ss_tot
    phi = float(np.arcsin((K - 1.0) / (K + 1.0)))
    return Envelope(cohesion=float(sigma_c / (2.0 * np.sqrt(K))), friction_angle=phi,
                    K=float(K), sigma_c=float(sigma_c), r2=r2, n_circles=int(s3.size))

