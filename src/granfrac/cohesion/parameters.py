"""Cohesion points and spring–damper parameters of every bonded pair (DESIGN §3, paper §2.2).

A pair (i, j) carries two cohesive interactions in 2D. With e the unit vector from centre i to
centre j and p = (−e_y, e_x), both grains get the points centre ± R p, and each point faces the
point of the other grain on the same side, so the interaction's initial frame is n = e, t = p.
"""

from __future__ import annotations

import numpy as np

from granfrac.cohesion.network import coordination
from granfrac.errors import GeometryError
from granfrac.state import BondSet

THICKNESS = 1.0  # 2D bodies have unit thickness (DESIGN §2)

# Cohesive interactions that share the paste of one pair in 2D: one on each side of the line of
# centres. Row 2p + k of a BondSet is side SIDES[k] of pair p.
SIDES = np.array([1.0, -1.0])


def paste_section(radius_eq_min: np.ndarray) -> np.ndarray:
    """S, the share of the paste's cross-section of one interaction: the 2D rule, S = r_min.

    In 2D with unit thickness the paste between two grains is as wide as the smaller grain
    (2 r_min) and is shared by its ``len(SIDES) = 2`` interactions, so S = 2 r_min · 1 / 2 = r_min.
    (In 3D it would be the disc of radius r_min shared by 3 interactions.)
    """
    paste_width = 2.0 * np.asarray(radius_eq_min, dtype=np.float64)
    return paste_width * THICKNESS / len(SIDES)


def shear_strength(sigma_r: float, nu: float) -> float:
    """σt = σr / (2 (1 + ν)), which makes the shear and tension thresholds equal (Eq. (10))."""
    return sigma_r / (2.0 * (1.0 + nu))


def build_bonds(
    pairs: np.ndarray,
    center: np.ndarray,
    angle: np.ndarray,
    mass: np.ndarray,
    radius_eq: np.ndarray,
    E: float,
    nu: float,
    sigma_r: float,
    R_over_r: float,
    damping_ratio: float,
) -> BondSet:
    """The cohesive interactions of the bonded pairs, two rows per pair (rows 2p and 2p + 1).

    For pair p = (i, j), with R = R_over_r · min(r_eq,i, r_eq,j) and S = paste_section(r_min):

    - points c_i ± R p and c_j ± R p, stored in the body frames (world offset rotated by −angle);
    - l0 = distance between facing points = |c_j − c_i|;
    - kn = E S / l0 (Eq. (3)), kt = G S / l0 with G = E / (2 (1 + ν)) (Eqs. (5), (6));
    - cn = ζ · 2 sqrt(kn m*), ct = ζ · 2 sqrt(kt m*), m* = m_i m_j / (m_i + m_j), ζ the ratio to
      critical damping;
    - dn_max = l0 σr / E (Eq. (8)), dt_max = 2 (1 + ν) l0 σt / E (Eq. (9)), equal by Eq. (10);
    - delta = 0, not broken.
    """
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    center, angle, mass, radius_eq = (
        np.asarray(a, dtype=np.float64) for a in (center, angle, mass, radius_eq)
    )
    i, j = pairs[:, 0], pairs[:, 1]

    axis = center[j] - center[i]
    l0 = np.linalg.norm(axis, axis=1)
    if (l0 == 0).any():
        p = int(np.flatnonzero(l0 == 0)[0])
        raise GeometryError(f"bonded grains {i[p]} and {j[p]} have the same centre: l0 = 0")
    e = axis / l0[:, None]
    perp = np.stack([-e[:, 1], e[:, 0]], axis=1)
    r_min = np.minimum(radius_eq[i], radius_eq[j])
    S = paste_section(r_min)
    kn = E * S / l0
    kt = E / (2.0 * (1.0 + nu)) * S / l0
    m_star = mass[i] * mass[j] / (mass[i] + mass[j])
    cn = damping_ratio * 2.0 * np.sqrt(kn * m_star)
    ct = damping_ratio * 2.0 * np.sqrt(kt * m_star)
    dn_max = l0 * sigma_r / E
    dt_max = 2.0 * (1.0 + nu) * l0 * shear_strength(sigma_r, nu) / E

    # (P, sides, 2) world offsets of the cohesion points from each centre, one row per point.
    offset = (R_over_r * r_min)[:, None, None] * SIDES[None, :, None] * perp[:, None, :]
    offset = offset.reshape(-1, 2)
    return BondSet(
        i=_per_side(i),
        j=_per_side(j),
        pair=_per_side(np.arange(len(pairs), dtype=np.int64)),
        point_i=_to_body_frame(offset, _per_side(angle[i])),
        point_j=_to_body_frame(offset, _per_side(angle[j])),
        l0=_per_side(l0),
        S=_per_side(S),
        kn=_per_side(kn),
        kt=_per_side(kt),
        cn=_per_side(cn),
        ct=_per_side(ct),
        dn_max=_per_side(dn_max),
        dt_max=_per_side(dt_max),
    )


def _per_side(per_pair: np.ndarray) -> np.ndarray:
    """Repeat each pair's row once per side: rows 2p and 2p + 1 come from row p."""
    return np.repeat(per_pair, len(SIDES), axis=0)


def _to_body_frame(offset: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """(B, 2) world offsets rotated by −angle: the same vectors in the body frames."""
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([c * offset[:, 0] + s * offset[:, 1], -s * offset[:, 0] + c * offset[:, 1]],
                    axis=1)


def mean_coordination(bonds: BondSet, n_grains: int) -> float:
    """Mean coordination 2 P / N of the distinct bonded pairs of ``bonds``, broken or not."""
    return coordination(n_grains, np.unique(bonds.pair))
