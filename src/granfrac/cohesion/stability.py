"""Stability of the explicit option for the bonds (DESIGN Appendix A, "Explicit option").

With forces from the start of the step, one bond is the damped oscillator
x'' = -ω² x - 2 ζ ω x' integrated by v⁺ = v + h (-ω² x - 2 ζ ω v), x⁺ = x + h (θ v⁺ + (1 - θ) v).
Its amplification matrix over one step is

    [[1 - θ h²ω²,  h - 2 θ ζ h²ω],
     [-h ω²,       1 - 2 ζ h ω ]],

and the scheme is stable while its spectral radius is at most 1. (For θ = ½ and ζ = 0 it is
never stable: energy grows as 1 + h²ω²/2 a step; the dampers are what make it usable.)
"""

from __future__ import annotations

import numpy as np

from granfrac.state import BondSet


def spectral_radius(h_omega: float, zeta: float, theta: float) -> float:
    """Largest |eigenvalue| of the one-step amplification matrix (with ω = 1, h = h_omega)."""
    h = h_omega
    a = np.array([[1.0 - theta * h * h, h - 2.0 * theta * zeta * h * h],
                  [-h, 1.0 - 2.0 * zeta * h]])
    return float(np.max(np.abs(np.linalg.eigvals(a))))


def largest_stable_h_omega(zeta: float, theta: float) -> float:
    """The largest h ω with spectral radius <= 1 (0 when no h > 0 is stable), by bisection
    from below: the first loss of stability as h ω grows from 0."""
    grid = np.linspace(1e-4, 4.0, 4001)
    stable = np.array([spectral_radius(x, zeta, theta) <= 1.0 + 1e-12 for x in grid])
    if not stable[0]:
        return 0.0
    first_bad = np.argmin(stable) if not stable.all() else len(grid) - 1
    lo, hi = grid[max(first_bad - 1, 0)], grid[first_bad]
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if spectral_radius(mid, zeta, theta) <= 1.0 + 1e-12 else (lo, mid)
    return float(lo)


def highest_frequency(bonds: BondSet, mass: np.ndarray, inertia: np.ndarray) -> float:
    """An upper bound of ω_max, the highest frequency of the whole bond network.

    Gershgorin's theorem on M⁻¹ K: every eigenvalue is below the largest row sum of |M⁻¹ K|.
    An interaction b of stiffness k_b = max(kn, kt) with lever r_b (its cohesion point's
    distance from the centre) gives the rows of its grain i at most
    2 k_b (1 / m_i + r_b² / I_i) (itself and the other grain, translation and rotation), so
    ω_max² <= max over grains of Σ_b 2 k_b (1 / m_i + r_b² / I_i).
    """
    if bonds.n == 0:
        return 0.0
    intact = ~bonds.broken
    k = np.maximum(bonds.kn, bonds.kt)[intact]
    rows = np.zeros(mass.shape[0])
    for body, point in ((bonds.i, bonds.point_i), (bonds.j, bonds.point_j)):
        b = body[intact]
        lever2 = np.sum(point[intact] ** 2, axis=1)
        rows += np.bincount(b, weights=2.0 * k * (1.0 / mass[b] + lever2 / inertia[b]),
                            minlength=mass.shape[0])
    return float(np.sqrt(rows.max()))
