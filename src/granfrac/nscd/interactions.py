"""The engine's interaction arrays as two records: the contacts and the cohesive interactions.

Each record is a ``NamedTuple`` of numpy arrays, which Numba passes to a kernel as one argument
and whose fields a kernel reads by name (``contacts.gap``): a kernel's signature then says which
record it works on, not thirty arrays in a row. Shapes: C is the contact capacity (two slots per
candidate pair), B the number of cohesive interactions; lever arms run from each body's centre
to the point, normals from body i to body j (``granfrac.state``).

Each record has two parts. The interactions' own state is indexed by interaction (``c``, ``b``):
contacts in pair order, cohesive interactions in the order of bonds.h5. What the sweep reads is
copied by each step's assembly into *rows* in sweep order (``row_*``, indexed by the position
``k`` in the sweep, ``order[k]`` the interaction): the Gauss–Seidel passes then stream a few
compact arrays from start to end instead of gathering a dozen, which made them 1.3–1.8 times
faster on the paper's sample (docs/performance.md). The rows' impulses go back to ``r`` at the
end of the step.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from granfrac.nscd.blocks import N_GROUPS
from granfrac.nscd.bonds import CONST_SIZE
from granfrac.nscd.local import FRAME_SIZE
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
    order: np.ndarray  # (C,) int64 contact at each position of the sweep (nscd.blocks)
    start: np.ndarray  # (N_GROUPS + 1,) int64 first position of each group in ``order``
    # Rows in sweep order, written by the assembly (nscd.contacts):
    row_ij: np.ndarray  # (C, 2) int64 bodies i, j
    row_frame: np.ndarray  # (C, FRAME_SIZE) H of the contact (nscd.local)
    row_law: np.ndarray  # (C, 5) W_nn, W_nt, W_tt, μ and the Signorini bound u_n⁺ >= unmin
    row_r: np.ndarray  # (C, 2) impulse, swept
    row_lever: np.ndarray  # (C, 4) lever arms (r_i, r_j), for moving the kept contacts
    row_visit: np.ndarray  # (C,) int64 rows of a local sweep (nscd.local.rows_to_visit)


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
    r: np.ndarray  # (B, 2) impulse of the step
    order: np.ndarray  # (B,) int64 intact interaction at each position of the sweep
    start: np.ndarray  # (N_GROUPS + 1,) int64; start[N_GROUPS] the number of intact ones
    # Rows in sweep order, written by the assembly and, for the next step, by the end of the
    # step (nscd.bonds):
    row_ij: np.ndarray  # (B, 2) int64 bodies i, j
    row_const: np.ndarray  # (B, CONST_SIZE) cohesion points and constants (nscd.bonds)
    row_frame: np.ndarray  # (B, FRAME_SIZE) H at the start of the step (nscd.local)
    row_law: np.ndarray  # (B, 8) (I + A W)⁻¹ row-major, A = h (h θ K + C), h K Δ
    row_r: np.ndarray  # (B, 2) impulse, swept
    row_visit: np.ndarray  # (B,) int64 rows of a local sweep (nscd.local.rows_to_visit)


def contact_arrays(capacity: int) -> ContactArrays:
    """Empty contact buffers for ``capacity`` points."""
    def zeros(*shape, dtype=np.float64):
        return np.zeros((capacity, *shape), dtype=dtype)
    index = np.int64
    return ContactArrays(i=zeros(dtype=index), j=zeros(dtype=index), normal=zeros(2),
                         point=zeros(2), gap=zeros(), mu=zeros(), feature=zeros(dtype=index),
                         slot=zeros(dtype=index), r=zeros(2), order=zeros(dtype=index),
                         start=np.zeros(N_GROUPS + 1, dtype=index),
                         row_ij=zeros(2, dtype=index), row_frame=zeros(FRAME_SIZE),
                         row_law=zeros(5), row_r=zeros(2), row_lever=zeros(4),
                         row_visit=zeros(dtype=index))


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
        broken=bonds.broken, r=np.zeros((n, 2)), order=np.zeros(n, dtype=np.int64),
        start=np.zeros(N_GROUPS + 1, dtype=np.int64), row_ij=np.zeros((n, 2), dtype=np.int64),
        row_const=np.zeros((n, CONST_SIZE)), row_frame=np.zeros((n, FRAME_SIZE)),
        row_law=np.zeros((n, 8)), row_r=np.zeros((n, 2)),
        row_visit=np.zeros(n, dtype=np.int64))
