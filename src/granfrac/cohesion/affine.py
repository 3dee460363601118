"""The affine (Voigt) estimate of the sample's modulus from its cohesive network alone.

An independent reference for E_M (docs/fidelity.md): if every grain followed the macroscopic
strain ε and did not turn, a cohesive interaction of length l along e (tangent t) would stretch
by Δn = l e·ε·e and shear by Δt = l t·ε·e, and the network's stress would be
σ = (1/A) Σ l (kn Δn e⊗e + kt Δt sym(t⊗e)). In Voigt form (ε_xx, ε_yy, 2ε_xy) that is
C = (1/A) Σ l² (kn a aᵀ + kt b bᵀ), with a = (c², s², cs) and b = (−cs, cs, (c² − s²)/2) for
e = (c, s). The modulus of a uniaxial-stress test along y (lateral faces free) is 1 / (C⁻¹)_yy.

The estimate is an upper bound of what the network alone gives (the grains relax non-affinely);
it is exact for a Bravais lattice of central springs (a triangular lattice: E = 2k/√3). A
measured E_M above it means that contacts carry part of the load from the start.
"""

from __future__ import annotations

import numpy as np


def affine_stiffness(i: np.ndarray, j: np.ndarray, kn: np.ndarray, kt: np.ndarray,
                     center: np.ndarray, area: float) -> np.ndarray:
    """The (3, 3) Voigt stiffness of the interactions joining grains i[b] and j[b] ((B,) int
    arrays, stiffnesses kn, kt (B,)), grain centres (N, 2), over the sample's ``area``."""
    axis = center[j] - center[i]
    length = np.hypot(axis[:, 0], axis[:, 1])
    c, s = axis[:, 0] / length, axis[:, 1] / length
    a = np.stack([c * c, s * s, c * s], axis=1)
    b = np.stack([-c * s, c * s, 0.5 * (c * c - s * s)], axis=1)
    weight = length**2
    return (np.einsum("b,bk,bl->kl", weight * kn, a, a)
            + np.einsum("b,bk,bl->kl", weight * kt, b, b)) / area


def affine_modulus(i, j, kn, kt, center, area) -> float:
    """Uniaxial-stress modulus along y of :func:`affine_stiffness`: 1 / (C⁻¹)_yy."""
    stiffness = affine_stiffness(i, j, kn, kt, center, area)
    return float(1.0 / np.linalg.inv(stiffness)[1, 1])
