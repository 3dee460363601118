"""The report's figures exist, have their size and are drawn; the geometry they rest on is right."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.image import imread

from granfrac.report import bond_angles, first_contact_angles, wall_segments
from granfrac.report.figures import DPI, ROSE_BINS, rose_shares
from granfrac.report.outlines import DISC_SIDES, grain_outlines
from granfrac.state import DISC, POLYGON, BondSet, Bodies

# Figure sizes in inches × DPI, as set in figures.py.
EXPECTED_PIXELS = {
    "stress_strain.png": (8.0, 5.5),
    "broken_maps.png": (15.0, 5.6),
    "orientations.png": (11.0, 6.4),
}


@pytest.mark.parametrize("name", sorted(EXPECTED_PIXELS))
def test_report_figure_has_its_size_and_is_not_blank(reported_run, name):
    image = imread(reported_run.path / "report" / name)
    width, height = EXPECTED_PIXELS[name]
    assert image.shape[:2] == (round(height * DPI), round(width * DPI))
    grey = image[..., :3].mean(axis=2)
    # A blank canvas has variance 0; these figures have ~0.015-0.02 (a tenth of it is ample).
    assert grey.var() > 1e-3
    assert np.mean(grey < 0.5) > 0.002  # some dark ink: text, axes, lines


def test_broken_maps_show_more_red_as_the_test_goes_on(reported_run):
    image = imread(reported_run.path / "report" / "broken_maps.png")[..., :3]
    red = (image[..., 0] > 0.7) & (image[..., 1] < 0.35) & (image[..., 2] < 0.35)
    columns = np.array_split(red, 4, axis=1)
    counts = [int(part.sum()) for part in columns]
    # No broken interaction at stage I; the share grows to 15% at stage IV.
    assert counts[0] == 0
    assert counts[1] < counts[3] and counts[2] < counts[3]


def test_a_stage_without_a_snapshot_has_a_panel_without_a_map(unsteady_report):
    """The unsteady run has no snapshot at the peak: panel III holds its title only."""
    image = imread(unsteady_report.run.path / "report" / "broken_maps.png")[..., :3]
    ink = image.mean(axis=2) < 0.9
    columns = np.array_split(ink[image.shape[0] // 4:], 4, axis=1)  # below the titles
    shares = [part.mean() for part in columns]
    assert shares[2] == 0.0
    assert min(shares[0], shares[1], shares[3]) > 0.05  # grains drawn


def test_rose_shares_sum_to_one_and_fold_opposite_normals():
    angle = np.array([0.1, 0.1 + np.pi, -np.pi + 0.1, 1.0, 3.0])
    shares = rose_shares(angle)
    assert shares.shape == (ROSE_BINS,)
    assert shares.sum() == pytest.approx(1.0)
    bin_of_first = int(0.1 // (np.pi / ROSE_BINS))
    assert shares[bin_of_first] == pytest.approx(3 / 5)
    assert rose_shares(np.zeros(0)).sum() == 0.0


def test_bond_angles_one_per_pair_from_i_to_j():
    center = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 2.0]])
    i, j = np.array([0, 0, 0, 0]), np.array([1, 1, 2, 2])
    zeros = np.zeros(4)
    bonds = BondSet(i=i, j=j, pair=np.array([0, 0, 1, 1]), point_i=np.zeros((4, 2)),
                    point_j=np.zeros((4, 2)), l0=zeros, S=zeros, kn=zeros, kt=zeros, cn=zeros,
                    ct=zeros, dn_max=zeros, dt_max=zeros)
    assert bond_angles(center, bonds) == pytest.approx([0.0, np.pi / 2])


def test_contact_angles_skip_walls_idle_contacts_and_empty_snapshots():
    class Snap:
        def __init__(self, ci, cj, normal, rn):
            self.contact_i, self.contact_j = np.array(ci), np.array(cj)
            self.contact_normal = np.array(normal, dtype=float).reshape(-1, 2)
            self.contact_rn = np.array(rn, dtype=float)

    n = 3
    only_walls = Snap([n], [0], [[0.0, 1.0]], [1.0])
    idle = Snap([0], [1], [[1.0, 0.0]], [0.0])  # within the alert distance, no force
    mixed = Snap([n, 0, 1], [1, 2, 2], [[0.0, 1.0], [np.sqrt(0.5), np.sqrt(0.5)], [1.0, 0.0]],
                 [1.0, 2.0, 0.0])
    k, angles = first_contact_angles([only_walls, idle, mixed], n)
    assert k == 2
    assert angles == pytest.approx([np.pi / 4])
    assert first_contact_angles([only_walls, idle], n)[0] is None


def test_outlines_rotate_and_place_polygons_and_discs():
    square = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])
    bodies = Bodies(kind=np.array([POLYGON, DISC]), center=np.zeros((2, 2)), angle=np.zeros(2),
                    velocity=np.zeros((2, 2)), omega=np.zeros(2), mass=np.ones(2),
                    inertia=np.ones(2), radius_eq=np.ones(2), radius_bound=np.array([1.0, 0.5]),
                    vertex_offsets=np.array([0, 4, 4]), vertices=square)
    center = np.array([[2.0, 3.0], [-1.0, 0.0]])
    angle = np.array([np.pi / 2, 0.3])
    vertices, offsets = grain_outlines(bodies, center, angle)
    assert offsets.tolist() == [0, 4, 4 + DISC_SIDES]
    # A quarter turn takes (1, 0) to (0, 1).
    assert vertices[0] == pytest.approx([2.0, 4.0])
    placed = bodies.copy()
    placed.center, placed.angle = center, angle
    assert vertices[:4] == pytest.approx(placed.world_polygon(0))
    disc = vertices[4:]
    assert np.linalg.norm(disc - center[1], axis=1) == pytest.approx(np.full(DISC_SIDES, 0.5))


def test_wall_segments_span_the_grains_along_each_wall():
    point = np.array([[0.0, 0.0], [5.0, 10.0]])
    normal = np.array([[0.0, 1.0], [0.0, -1.0]])
    vertices = np.array([[1.0, 2.0], [4.0, 8.0], [2.5, 5.0]])
    segments = wall_segments(point, normal, vertices)
    assert segments.shape == (2, 2, 2)
    for wall, y in enumerate((0.0, 10.0)):
        xs = sorted(segments[wall][:, 0])
        assert xs == pytest.approx([1.0, 4.0])
        assert segments[wall][:, 1] == pytest.approx([y, y])
