"""The bond network: Delaunay pairs, the sliver rule, coordination and its random reduction."""

from __future__ import annotations

import functools

import numpy as np
import pytest
from scipy.spatial import ConvexHull, cKDTree

from granfrac.cohesion.network import (
    bond_counts,
    coordination,
    delaunay_pairs,
    interior_coordination,
    interior_mask,
    reduce_to_coordination,
)
from granfrac.errors import GeometryError

HULL_EDGE_FACTOR = 1.5  # the config's default


def relaxed_discs(n: int, solid_fraction: float, seed: int, aspect: float = 1.2):
    """Discs of radii uniform in [0.25, 0.75] (mean diameter 1) in a box of height/width ``aspect``.

    Random centres, then sweeps that push every overlapping pair apart by half its overlap and
    keep the discs inside the box: neighbours end up touching or nearly, as after compaction
    (residual overlaps at φ = 0.84 are at most ~0.2), and the outer discs lie along the walls.
    """
    rng = np.random.default_rng(seed)
    radius = rng.uniform(0.25, 0.75, n)
    width = np.sqrt(np.pi * np.sum(radius**2) / (solid_fraction * aspect))
    size = np.array([width, aspect * width])
    center = rng.uniform(0.0, 1.0, (n, 2)) * size
    for _ in range(300):
        i, j = cKDTree(center).query_pairs(1.5, output_type="ndarray").T
        axis = center[j] - center[i]
        dist = np.linalg.norm(axis, axis=1)
        overlap = np.maximum(radius[i] + radius[j] - dist, 0.0)
        push = (0.5 * overlap / dist)[:, None] * axis
        np.add.at(center, i, -push)
        np.add.at(center, j, push)
        center = np.clip(center, radius[:, None], size - radius[:, None])
    return center, radius


def hex_discs(n: int, solid_fraction: float, jitter: float, seed: int, aspect: float = 1.2):
    """Discs of radii uniform in [0.25, 0.75] on a hexagonal lattice, each centre moved by up to
    ``jitter`` lattice spacings; the spacing gives the solid fraction. Radii and positions are
    independent, so neighbours do not touch."""
    rng = np.random.default_rng(seed)
    radius = rng.uniform(0.25, 0.75, n)
    spacing = np.sqrt(np.pi * np.mean(radius**2) / (solid_fraction * np.sqrt(3.0) / 2.0))
    n_cols = int(round(np.sqrt(n * np.sqrt(3.0) / (2.0 * aspect))))
    col, row = np.meshgrid(np.arange(n_cols), np.arange(n // n_cols))
    center = spacing * np.stack([col + 0.5 * (row % 2), np.sqrt(3.0) / 2.0 * row], axis=-1)
    center = center.reshape(-1, 2) + rng.uniform(-jitter, jitter, (col.size, 2)) * spacing
    return center, radius[: col.size]


def depth(center: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """Distance of each centre to the convex hull of the centres, in mean diameters."""
    equations = ConvexHull(center).equations
    return -(center @ equations[:, :2].T + equations[:, 2]).max(axis=1) / (2.0 * radius.mean())


def dropped_pairs(full: np.ndarray, kept: np.ndarray) -> np.ndarray:
    """Rows of ``full`` that are not in ``kept`` (both (P, 2), i < j)."""
    kept_keys = set(map(tuple, kept.tolist()))
    return np.array([p for p in full.tolist() if tuple(p) not in kept_keys]).reshape(-1, 2)


PACKINGS = {
    "dense": lambda: relaxed_discs(2500, 0.84, seed=3),
    "loose": lambda: relaxed_discs(2500, 0.60, seed=4),
    "hex_dense": lambda: hex_discs(3000, 0.84, jitter=0.1, seed=5),
    "hex_loose": lambda: hex_discs(3000, 0.60, jitter=0.4, seed=6),
}


@functools.cache
def make_packing(name: str):
    return PACKINGS[name]()


@pytest.fixture(params=sorted(PACKINGS))
def packing(request):
    return make_packing(request.param)


@pytest.fixture
def dense():
    return make_packing("dense")


def test_pairs_are_sorted_unique_and_ordered(packing):
    center, radius = packing
    pairs, _ = delaunay_pairs(center, radius, HULL_EDGE_FACTOR)
    assert pairs.dtype == np.int64
    assert (pairs[:, 0] < pairs[:, 1]).all()
    assert (np.diff(pairs[:, 0] * len(center) + pairs[:, 1]) > 0).all()  # strictly lexicographic


def test_interior_coordination_is_six_whatever_the_solid_fraction(packing):
    # Euler's relation gives a mean degree of 6 for the interior of a planar triangulation.
    center, radius = packing
    pairs, stats = delaunay_pairs(center, radius, HULL_EDGE_FACTOR)
    mask = interior_mask(center, radius)
    assert mask.sum() > 0.75 * len(center)
    assert 5.7 <= interior_coordination(pairs, mask) <= 6.1
    assert stats["n_unbonded"] <= 1


def test_sliver_rule_drops_only_edges_of_the_outer_layer(packing):
    center, radius = packing
    full, no_peel = delaunay_pairs(center, radius, np.inf)
    pairs, stats = delaunay_pairs(center, radius, HULL_EDGE_FACTOR)
    dropped = dropped_pairs(full, pairs)

    assert no_peel["n_pairs_dropped"] == 0 and no_peel["n_triangles_peeled"] == 0
    assert stats["n_pairs_delaunay"] == len(full)
    assert stats["n_pairs_dropped"] == len(dropped) > 0
    assert len(pairs) + len(dropped) == len(full)
    # Every dropped edge touches the outer layer (one largest diameter, 1.5 d, from the hull;
    # measured at most 0.9 d) ...
    assert depth(center, radius)[dropped].min(axis=1).max() < 1.5
    # ... and none touches an interior grain (more than 2 d from the hull).
    assert not interior_mask(center, radius)[dropped].any()


def test_sliver_rule_leaves_no_long_edge_in_a_dense_packing(dense):
    # In a dense packing every kept edge joins grains in contact or nearly (measured: ratio of
    # length to r_i + r_j at most 2.8, median 1.0); the raw triangulation has hull edges ~60.
    center, radius = dense
    full, _ = delaunay_pairs(center, radius, np.inf)
    pairs, _ = delaunay_pairs(center, radius, HULL_EDGE_FACTOR)

    def ratio(p):
        return np.linalg.norm(center[p[:, 1]] - center[p[:, 0]], axis=1) / radius[p].sum(axis=1)

    assert ratio(full).max() > 10.0
    assert ratio(pairs).max() < 3.0


def test_hex_lattice_of_touching_discs_keeps_exactly_the_contacts():
    # Equal touching discs on a hexagonal lattice: the zigzag sides make flat hull triangles whose
    # hull edge is sqrt(3) d long; once they are peeled, the network is exactly the contacts.
    col, row = np.meshgrid(np.arange(12), np.arange(15))
    center = np.stack([col + 0.5 * (row % 2), np.sqrt(3.0) / 2.0 * row], axis=-1).reshape(-1, 2)
    radius = np.full(len(center), 0.5)
    pairs, stats = delaunay_pairs(center, radius, HULL_EDGE_FACTOR)
    full, _ = delaunay_pairs(center, radius, np.inf)

    contacts = cKDTree(center).query_pairs(1.0 + 1e-9, output_type="ndarray")
    contacts = np.unique(np.sort(contacts, axis=1), axis=0)
    np.testing.assert_array_equal(pairs, contacts)
    lengths = np.linalg.norm(np.diff(center[dropped_pairs(full, pairs)], axis=1)[:, 0], axis=1)
    np.testing.assert_allclose(lengths, np.sqrt(3.0), rtol=1e-12)
    # 15 rows: the 8 even rows are outer on the left (7 edges), the 7 odd rows on the right (6).
    assert stats["n_pairs_dropped"] == 13


def test_only_flat_triangles_are_peeled():
    # A flat triangle (0, 1, 2) in front of grain 3: its hull edge 0-2 (length 2 > 1.5 × 1) is
    # dropped; the hull edges 0-3 and 2-3 (sqrt 2 < 1.5) stay.
    center = np.array([[0.0, 0.0], [1.0, -0.1], [2.0, 0.0], [1.0, -1.0]])
    pairs, stats = delaunay_pairs(center, np.full(4, 0.5), HULL_EDGE_FACTOR)
    np.testing.assert_array_equal(pairs, [[0, 1], [0, 3], [1, 2], [1, 3], [2, 3]])
    assert stats["n_triangles_peeled"] == 1 and stats["peel_passes"] == 1
    # An equilateral triangle of small grains is far from a sliver: it is kept, however long
    # its edges are against the radii (ratio 5).
    triangle = np.array([[0.0, 0.0], [1.0, 0.0], [0.5, np.sqrt(0.75)]])
    pairs, _ = delaunay_pairs(triangle, np.full(3, 0.1), HULL_EDGE_FACTOR)
    np.testing.assert_array_equal(pairs, [[0, 1], [0, 2], [1, 2]])


def test_coordination_counts_each_pair_for_both_grains():
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.1]])  # 4 sides + 1 diagonal
    pairs, _ = delaunay_pairs(square, np.full(4, 0.5), HULL_EDGE_FACTOR)
    assert len(pairs) == 5
    assert coordination(4, pairs) == pytest.approx(2.5, abs=1e-15)
    assert bond_counts(4, pairs).sum() == 10


def test_interior_mask_is_two_diameters_from_the_hull():
    col, row = np.meshgrid(np.arange(11.0), np.arange(11.0))  # unit square lattice, d = 1
    center = np.stack([col.ravel(), row.ravel()], axis=1)
    mask = interior_mask(center, np.full(len(center), 0.5))
    # Distances to the hull are 0..5; more than 2 leaves the 5 × 5 block of distances 3..5.
    assert mask.sum() == 25
    assert mask[(col.ravel() == 5) & (row.ravel() == 5)].all()
    assert not mask[(col.ravel() == 2) | (row.ravel() == 8)].any()
    assert np.isnan(interior_coordination(np.empty((0, 2), np.int64), np.zeros(4, bool)))


@pytest.mark.parametrize("z_target", [4.0, 3.0])
def test_reduction_reaches_the_target_coordination(dense, z_target):
    center, radius = dense
    pairs, _ = delaunay_pairs(center, radius, HULL_EDGE_FACTOR)
    reduced = reduce_to_coordination(pairs, len(center), z_target, np.random.default_rng(7))
    # round(z N / 2) pairs are kept, so z is reached to 1 / N = 4e-4.
    assert coordination(len(center), reduced) == pytest.approx(z_target, abs=0.02)
    assert len(reduced) == round(z_target * len(center) / 2)
    # A subset of the original pairs, in the same order.
    assert len(dropped_pairs(reduced, pairs)) == 0
    assert (np.diff(reduced[:, 0] * len(center) + reduced[:, 1]) > 0).all()


def test_reduction_is_seeded(dense):
    center, radius = dense
    pairs, _ = delaunay_pairs(center, radius, HULL_EDGE_FACTOR)

    def reduce(seed):
        return reduce_to_coordination(pairs, len(center), 4.0, np.random.default_rng(seed))

    np.testing.assert_array_equal(reduce(11), reduce(11))
    assert len(dropped_pairs(reduce(11), reduce(12))) > 0.1 * len(reduce(11))


def test_reduction_above_the_current_coordination_keeps_every_pair(dense):
    center, radius = dense
    pairs, _ = delaunay_pairs(center, radius, HULL_EDGE_FACTOR)
    kept = reduce_to_coordination(pairs, len(center), 6.5, np.random.default_rng(0))
    np.testing.assert_array_equal(kept, pairs)
    with pytest.raises(GeometryError, match="z_target"):
        reduce_to_coordination(pairs, len(center), -1.0, np.random.default_rng(0))


def test_refuses_fewer_than_three_grains():
    with pytest.raises(GeometryError, match="at least 3 grains, got 2"):
        delaunay_pairs(np.array([[0.0, 0.0], [1.0, 0.0]]), np.full(2, 0.5), HULL_EDGE_FACTOR)


@pytest.mark.parametrize(
    "center",
    [
        [[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]],
        [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0]],
        [[0.0, 0.0], [1.0, 1.0 + 1e-13], [2.0, 2.0], [3.0, 3.0 - 1e-13]],
    ],
)
def test_refuses_collinear_centres(center):
    center = np.array(center)
    with pytest.raises(GeometryError, match="collinear"):
        delaunay_pairs(center, np.full(len(center), 0.5), HULL_EDGE_FACTOR)


@pytest.mark.parametrize(
    ("center", "why"),
    [
        ([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 0.0]], r"coincide: grains \[1\] share"),
        ([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1e-14]], "nearly coincide: grains 1 and 3"),
        ([[0, 0], [1, 0], [0, 1], [1, 1e-14], [1, 1]], r"nearly coincide: 1 .*grains \[3\]"),
    ],
)
def test_refuses_coincident_centres(center, why):
    with pytest.raises(GeometryError, match=why):
        delaunay_pairs(np.array(center), np.full(len(center), 0.5), HULL_EDGE_FACTOR)
