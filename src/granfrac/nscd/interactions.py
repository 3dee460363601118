"""The engine's interaction arrays as two records: the contacts and the cohesive interactions.

Each record is a ``NamedTuple`` of numpy arrays, which Numba passes to a kernel as one argument
and whose fields a kernel reads by name (``contacts.ri``): a kernel's signature then says which
record it works on, not thirty arrays in a row. Shapes: C is the contact capacity (two slots per
candidate pair), B the number of cohesive interactions; lever arms run from each body's centre
to the point, normals from body i to body j (``granfrac.state``).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from granfrac.nscd.blocks import N_GROUPS
from granfrac.state import BondSet


class ContactArrays(NamedTuple):
    """The contact points of a step, in pair order; rows i, j of ``q``, ``v``, ``inv_m``."""

    i: np.ndarray  # (C,) int64, body i (a wall's row for a wall contact)
    j: np.ndarray  # (C,) int64, body j (a grain)
    normal: np.ndarray  # (C, 2) unit normal from i to j
    point: np.ndarray  # (C, 2) world contact point
    gap: np.ndarray  # (C,) signed gap, negative when overlapping
    mu: np.ndarray  # (C,) friction coefficient
    feature: np.ndarray  # (C,) int64 feature id (contact.narrow)
    slot: np.ndarray  # (C,) int64 warm-start slot of the pair (contact.detect)
    r: np.ndarray  # (C, 2) impulse (r_n, r_t) of the step
    ri: np.ndarray  # (C, 2) lever arm on i
    rj: np.ndarray  # (C, 2) lever arm on j
    w: np.ndarray  # (C, 3) Delassus block (W_nn, W_nt, W_tt)
    unmin: np.ndarray  # (C,) Signorini bound u_n⁺ >= unmin (nscd.contacts)
    order: np.ndarray  # (C,) int64 sweep order, grouped by blocks (nscd.blocks)
    start: np.ndarray  # (N_GROUPS + 1,) int64 first position of each group in ``order``


class BondArrays(NamedTuple):
    """The cohesive interactions: their constants (from a BondSet), their state and the
    per-step constants of the implicit law (nscd.bonds)."""

    i: np.ndarray  # (B,) int64
    j: np.ndarray  # (B,) int64
    point_i: np.ndarray  # (B, 2) cohesion point in the frame of i
    point_j: np.ndarray  # (B, 2) cohesion point in the frame of j
    l0: np.ndarray  # (B,) rest length
    kn: np.ndarray  # (B,) stiffnesses and damping coefficients
    kt: np.ndarray
    cn: np.ndarray
    ct: np.ndarray
    dn_max: np.ndarray  # (B,) breakage thresholds, Eqs. (8)-(9)
    dt_max: np.ndarray
    delta: np.ndarray  # (B, 2) displacement (Δn, Δt), the BondSet's own array
    broken: np.ndarray  # (B,) bool, the BondSet's own array
    normal: np.ndarray  # (B, 2) frame at the start of the step
    ri: np.ndarray  # (B, 2) lever arms at the start of the step
    rj: np.ndarray
    energy: np.ndarray  # (B, 3) the step's elastic, released and damped energy (nscd.bonds)
    broke_now: np.ndarray  # (B,) bool, broken in this step
    minv: np.ndarray  # (B, 4) (I + A W)⁻¹, row-major
    bias: np.ndarray  # (B, 2) h K Δ
    a: np.ndarray  # (B, 2) A = h (h θ K + C)
    u0: np.ndarray  # (B, 2) local velocity at the start of the step
    r: np.ndarray  # (B, 2) impulse of the step
    order: np.ndarray  # (B,) int64 sweep order, grouped by blocks
    start: np.ndarray  # (N_GROUPS + 1,) int64


def contact_arrays(capacity: int) -> ContactArrays:
    """Empty contact buffers for ``capacity`` points."""
    def zeros(*shape, dtype=np.float64):
        return np.zeros((capacity, *shape), dtype=dtype)
    index = np.int64
    return ContactArrays(i=zeros(dtype=index), j=zeros(dtype=index), normal=zeros(2),
                         point=zeros(2), gap=zeros(), mu=zeros(), feature=zeros(dtype=index),
                         slot=zeros(dtype=index), r=zeros(2), ri=zeros(2), rj=zeros(2),
                         w=zeros(3), unmin=zeros(), order=zeros(dtype=index),
                         start=np.zeros(N_GROUPS + 1, dtype=index))


def bond_arrays(bonds: BondSet) -> BondArrays:
    """The engine's record of ``bonds``; ``delta`` and ``broken`` stay the BondSet's arrays."""
    n = bonds.n

    def const(values, *shape):
        return np.ascontiguousarray(values, dtype=np.float64).reshape(n, *shape)

    return BondArrays(
        i=np.ascontiguousarray(bonds.i, dtype=np.int64),
        j=np.ascontiguousarray(bonds.j, dtype=np.int64),
        point_i=const(bonds.point_i, 2), point_j=const(bonds.point_j, 2), l0=const(bonds.l0),
        kn=const(bonds.kn), kt=const(bonds.kt), cn=const(bonds.cn), ct=const(bonds.ct),
        dn_max=const(bonds.dn_max), dt_max=const(bonds.dt_max), delta=bonds.delta,
        broken=bonds.broken, normal=np.zeros((n, 2)), ri=np.zeros((n, 2)),
        rj=np.zeros((n, 2)), energy=np.zeros((n, 3)),
        broke_now=np.zeros(n, dtype=np.bool_), minv=np.zeros((n, 4)), bias=np.zeros((n, 2)),
        a=np.zeros((n, 2)), u0=np.zeros((n, 2)), r=np.zeros((n, 2)),
        order=np.zeros(n, dtype=np.int64), start=np.zeros(N_GROUPS + 1, dtype=np.int64))
