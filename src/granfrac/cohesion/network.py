"""The bond network: which grains share cohesive paste (DESIGN §3 "Bond network", paper §3.1).

Every edge of the Delaunay triangulation of the grain centres is a bonded pair. Along the hull
of the sample the triangulation also joins grains that are far apart (flat "sliver" triangles
between grains of the outer layer); those are removed by the rule of :func:`delaunay_pairs`.
Interior grains then have 6 bonds on average whatever the solid fraction (Gervois et al., 1995),
and :func:`reduce_to_coordination` removes bonds at random to a lower mean coordination.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull, Delaunay, QhullError

from granfrac.errors import GeometryError

# Face k of a triangle is the edge opposite its vertex k, as in ``Delaunay.neighbors``.
_FACE_START = np.array([1, 2, 0])
_FACE_END = np.array([2, 0, 1])


def delaunay_pairs(
    center: np.ndarray, radius_eq: np.ndarray, hull_edge_factor: float
) -> tuple[np.ndarray, dict]:
    """Bonded pairs from the Delaunay triangulation of the centres, slivers peeled off the hull.

    Sliver rule: a triangle with an edge (i, j) on the hull is removed when that edge is

    - too long: |c_j − c_i| > ``hull_edge_factor`` × (r_eq,i + r_eq,j), so that grains i and j
      are neither in contact nor close to it; and
    - the long side of a flat triangle: the angle at the third grain k is obtuse,
      (c_i − c_k)·(c_j − c_k) < 0, i.e. k lies inside the circle of diameter (i, j) and the edge
      passes in front of it.

    Removing a triangle exposes its other edges, which are tested in turn, until no hull edge
    qualifies. Peeling only ever adds candidates, so the result does not depend on the order of
    removal. Edges that belong to no kept triangle are dropped. The flatness condition stops the
    peeling from eating into loose packings, where a regular triangle at the hull can have a long
    edge between two small grains: the interior keeps such edges too.

    Parameters
    ----------
    center : (N, 2) grain centres. radius_eq : (N,) equivalent radii.
    hull_edge_factor : threshold ratio of a hull edge's length to the sum of its grains' radii
        (``np.inf`` keeps the whole triangulation).

    Returns
    -------
    pairs : (P, 2) int64, ``i < j`` in each row, rows sorted lexicographically.
    stats : ``n_triangles``, ``n_triangles_peeled``, ``peel_passes``, ``n_pairs_delaunay``,
        ``n_pairs_dropped``, ``n_unbonded`` (grains left without any bond).
    """
    center = np.asarray(center, dtype=np.float64)
    radius_eq = np.asarray(radius_eq, dtype=np.float64)
    if not hull_edge_factor > 0:
        raise GeometryError(f"hull_edge_factor must be > 0, got {hull_edge_factor}")
    tri = _triangulate(center)

    # (T, 3) per face: its two grains, and the opposite grain (vertex k faces face k).
    start = center[tri.simplices[:, _FACE_START]]
    end = center[tri.simplices[:, _FACE_END]]
    apex = center[tri.simplices]
    reach = radius_eq[tri.simplices[:, _FACE_START]] + radius_eq[tri.simplices[:, _FACE_END]]
    too_long = np.linalg.norm(end - start, axis=2) > hull_edge_factor * reach
    flat = np.einsum("tkd,tkd->tk", start - apex, end - apex) < 0
    sliver_face = too_long & flat

    kept = np.ones(len(tri.simplices), dtype=bool)
    passes = 0
    while True:
        # A face is on the current hull when its neighbour is outside (-1) or already peeled.
        on_hull = (tri.neighbors < 0) | ~kept[tri.neighbors]
        peel = kept & (on_hull & sliver_face).any(axis=1)
        if not peel.any():
            break
        kept &= ~peel
        passes += 1
    if not kept.any():
        raise GeometryError(
            f"the sliver rule removed every triangle: hull_edge_factor = {hull_edge_factor} "
            "is too small for grains this far apart"
        )

    pairs = _unique_edges(tri.simplices[kept])
    all_pairs = _unique_edges(tri.simplices)
    stats = {
        "n_triangles": int(len(tri.simplices)),
        "n_triangles_peeled": int((~kept).sum()),
        "peel_passes": passes,
        "n_pairs_delaunay": int(len(all_pairs)),
        "n_pairs_dropped": int(len(all_pairs) - len(pairs)),
        "n_unbonded": int((bond_counts(center.shape[0], pairs) == 0).sum()),
    }
    return pairs, stats


def _triangulate(center: np.ndarray) -> Delaunay:
    """Delaunay triangulation of the centres, refusing sets that do not span a 2D region."""
    n = center.shape[0]
    if center.ndim != 2 or center.shape[1] != 2:
        raise GeometryError(f"centres must have shape (N, 2), got {center.shape}")
    if n < 3:
        raise GeometryError(f"a bond network needs at least 3 grains, got {n}")
    _, first, counts = np.unique(center, axis=0, return_index=True, return_counts=True)
    if (counts > 1).any():
        shared = np.sort(first[counts > 1])
        raise GeometryError(
            f"grain centres coincide: grains {shared[:5].tolist()} share their centre with "
            f"{int((counts - 1).sum())} other grains in all; the triangulation is undefined"
        )
    try:
        tri = Delaunay(center)
    except QhullError as exc:
        raise GeometryError(
            f"the {n} grain centres are collinear (or nearly): no triangulation exists"
        ) from exc
    extent = float(np.ptp(center, axis=0).max())
    # Qhull may triangulate nearly collinear centres into needles; refuse a hull that has, relative
    # to the square of the set's extent, no area.
    if ConvexHull(center).volume <= 1e-12 * extent**2:
        raise GeometryError(f"the {n} grain centres span a zero area: they are collinear")
    if len(tri.coplanar):
        raise GeometryError(
            f"grain centres nearly coincide: {len(tri.coplanar)} lie too close to another one to "
            f"be triangulated (grains {tri.coplanar[:5, 0].tolist()})"
        )
    # Every centre's nearest neighbour is joined to it by a Delaunay edge: the shortest edge is
    # the closest pair of centres.
    edges = _unique_edges(tri.simplices)
    length = np.linalg.norm(center[edges[:, 1]] - center[edges[:, 0]], axis=1)
    if length.min() <= 1e-9 * extent:
        i, j = edges[np.argmin(length)]
        raise GeometryError(
            f"grain centres nearly coincide: grains {i} and {j} are {length.min():.3g} apart"
        )
    return tri


def _unique_edges(simplices: np.ndarray) -> np.ndarray:
    """The distinct edges (i < j, sorted lexicographically) of a set of triangles (T, 3)."""
    edges = np.sort(
        np.stack([simplices[:, _FACE_START], simplices[:, _FACE_END]], axis=2).reshape(-1, 2),
        axis=1,
    ).astype(np.int64)
    return np.unique(edges, axis=0).reshape(-1, 2)


def bond_counts(n_grains: int, pairs: np.ndarray) -> np.ndarray:
    """(N,) int64: the number of bonded pairs of each grain."""
    return np.bincount(np.asarray(pairs).ravel(), minlength=n_grains).astype(np.int64)


def coordination(n_grains: int, pairs: np.ndarray) -> float:
    """Mean coordination z = 2 P / N, each pair counted once for each of its grains."""
    return 2.0 * len(pairs) / n_grains


def interior_mask(center: np.ndarray, radius_eq: np.ndarray, margin: float = 2.0) -> np.ndarray:
    """(N,) bool: grains farther than ``margin`` mean diameters from the sample's boundary.

    The boundary is the convex hull of the centres; the distance of an inside point x to it is
    min over hull lines of −(a·x + b), with ``a`` the outward unit normal of the line.
    """
    equations = ConvexHull(center).equations
    distance = -(center @ equations[:, :2].T + equations[:, 2]).max(axis=1)
    return distance > margin * 2.0 * float(np.mean(radius_eq))


def interior_coordination(pairs: np.ndarray, mask: np.ndarray) -> float:
    """Mean number of bonds of the grains where ``mask`` is true (NaN if there are none)."""
    if not mask.any():
        return float("nan")
    return float(bond_counts(mask.shape[0], pairs)[mask].mean())


def reduce_to_coordination(
    pairs: np.ndarray, n_grains: int, z_target: float, rng: np.random.Generator
) -> np.ndarray:
    """Remove pairs at random down to the mean coordination ``z_target`` (paper §3.2.4).

    Keeps ``round(z_target N / 2)`` pairs drawn uniformly without replacement from ``rng``, in
    their original (sorted) order. A ``z_target`` at or above the current coordination keeps
    every pair. Grains may be left without any bond: the removal is blind to the grains.
    """
    if not z_target >= 0:
        raise GeometryError(f"z_target must be >= 0, got {z_target}")
    n_keep = int(round(z_target * n_grains / 2.0))
    if n_keep >= len(pairs):
        return pairs
    keep = np.sort(rng.choice(len(pairs), size=n_keep, replace=False))
    return pairs[keep]
