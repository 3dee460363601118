"""The Brazilian specimen and its tensile strength: the disc cut from a packing, against the
geometry it must have, and BTS = 2 F_peak / (π D) on constructed force series."""

import numpy as np
import pytest
import shapely

from granfrac.errors import GeometryError
from granfrac.geometry.polygon import bodies_from_shapes, regular_polygon
from granfrac.nscd.engine import Engine, StepParameters
from granfrac.report import labtests as report_labtests
from granfrac.stages.labtests.brazilian import (MIN_GRAINS, RIM_SEGMENTS, brazilian_disc,
                                                splitting_stress, tensile_strength)
from granfrac.state import WALL_BOTTOM, WALL_LEFT, WALL_RIGHT, WALL_TOP, box_walls

SIDE = 20  # grains per row and column of the synthetic packing
DEPTH = 0.1
MIN_AREA = 0.5


def packing(seed: int = 3):
    """SIDE × SIDE regular pentagons (circumradius 0.5, random angles) on a jittered unit grid,
    the box's walls touching the outermost cells, and the Delaunay-free pairs of grid
    neighbours (right and up) as bonded pairs."""
    rng = np.random.default_rng(seed)
    gx, gy = np.meshgrid(np.arange(SIDE), np.arange(SIDE))
    center = np.column_stack((gx.ravel() + 0.5, gy.ravel() + 0.5))
    center += rng.uniform(-0.02, 0.02, size=center.shape)
    shapes = [regular_polygon(5, 0.5, a) for a in rng.uniform(0, 2 * np.pi / 5, SIDE * SIDE)]
    bodies = bodies_from_shapes(shapes, center, 0.0)
    k = np.arange(SIDE * SIDE).reshape(SIDE, SIDE)
    pairs = np.vstack((np.column_stack((k[:, :-1].ravel(), k[:, 1:].ravel())),
                       np.column_stack((k[:-1, :].ravel(), k[1:, :].ravel()))))
    return bodies, box_walls(0.0, SIDE, 0.0, SIDE), pairs


@pytest.fixture(scope="module")
def cut():
    bodies, walls, pairs = packing()
    diameter = 15.0
    disc, platens, disc_pairs, index = brazilian_disc(bodies, walls, pairs, diameter, DEPTH,
                                                      MIN_AREA)
    return bodies, pairs, diameter, disc, platens, disc_pairs, index


def test_the_disc_holds_the_grains_whose_centre_lies_inside(cut):
    bodies, _, diameter, disc, _, _, index = cut
    centre = np.array([SIDE / 2, SIDE / 2])
    inside = np.flatnonzero(np.linalg.norm(bodies.center - centre, axis=1) < diameter / 2)
    # Every kept grain is inside; those left out were cut to less than MIN_AREA of themselves.
    assert set(index) <= set(inside)
    dropped = sorted(set(inside) - set(index))
    rim = shapely.Point(centre).buffer(diameter / 2, quad_segs=RIM_SEGMENTS // 4)
    band = shapely.box(0, centre[1] - diameter / 2 + DEPTH, SIDE,
                       centre[1] + diameter / 2 - DEPTH)
    for i in dropped:
        grain = shapely.Polygon(bodies.world_polygon(i))
        assert grain.intersection(rim).intersection(band).area < MIN_AREA * grain.area
    assert len(dropped) < 0.05 * len(inside)
    assert disc.n == len(index) >= MIN_GRAINS


def test_the_rim_is_the_circle_and_the_cut_grains_lie_on_it(cut):
    bodies, _, diameter, disc, _, _, index = cut
    centre = np.array([SIDE / 2, SIDE / 2])
    radius = diameter / 2
    sagitta = radius * (1 - np.cos(np.pi / RIM_SEGMENTS))
    distances = [np.linalg.norm(disc.world_polygon(g) - centre, axis=1) for g in range(disc.n)]
    assert max(d.max() for d in distances) <= radius * (1 + 1e-12)
    # A grain that crossed the circle now has vertices on its drawn rim (between the chord
    # and the arc), and its area is its part inside the drawn circle.
    rim = shapely.Point(centre).buffer(radius, quad_segs=RIM_SEGMENTS // 4)
    crossing = [g for g in range(disc.n)
                if not rim.contains(shapely.Polygon(bodies.world_polygon(index[g])))]
    assert len(crossing) > 10
    for g in crossing:
        assert distances[g].max() >= radius - sagitta - 1e-9
    total = shapely.union_all([shapely.Polygon(disc.world_polygon(g)) for g in range(disc.n)])
    assert total.difference(rim).area < 1e-9


def test_the_platens_touch_flat_faces(cut):
    bodies, _, diameter, disc, platens, _, _ = cut
    top, bottom = platens.point[WALL_TOP, 1], platens.point[WALL_BOTTOM, 1]
    # The grid leaves a pore where the circle is highest: the flats lie DEPTH inside the
    # highest and lowest points that the grains cut to the circle reach.
    centre = np.array([SIDE / 2, SIDE / 2])
    rim = shapely.Point(centre).buffer(diameter / 2, quad_segs=RIM_SEGMENTS // 4)
    inside = np.linalg.norm(bodies.center - centre, axis=1) < diameter / 2
    to_rim = [shapely.Polygon(bodies.world_polygon(i)).intersection(rim)
              for i in np.flatnonzero(inside)]
    assert top == pytest.approx(max(g.bounds[3] for g in to_rim) - DEPTH, abs=1e-12)
    assert bottom == pytest.approx(min(g.bounds[1] for g in to_rim) + DEPTH, abs=1e-12)
    assert not platens.active[[WALL_LEFT, WALL_RIGHT]].any()
    corners = np.vstack([disc.world_polygon(g) for g in range(disc.n)])
    assert corners[:, 1].max() == top and corners[:, 1].min() == bottom
    # A flat face of a grain on each platen, within the chord of the circle there.
    for y in (top, bottom):
        on = corners[corners[:, 1] == y, 0]
        chord = 2 * np.sqrt((diameter / 2) ** 2 - (y - SIDE / 2) ** 2)
        assert on.size >= 2
        assert 0.1 < np.ptp(on) <= chord
    # The engine sees contacts of both platens at gap 0 at once.
    engine = Engine(disc, platens, StepParameters())
    nc = engine.detect()
    wall_rows = engine.contacts.i[:nc] - disc.n
    for wall in (WALL_TOP, WALL_BOTTOM):
        gaps = engine.contacts.gap[:nc][wall_rows == wall]
        assert gaps.size and np.abs(gaps).min() < 1e-12


def test_the_bonded_pairs_are_the_packings_inside_the_disc(cut):
    _, pairs, _, _, _, disc_pairs, index = cut
    kept = set(index)
    expected = {(i, j) for i, j in pairs if i in kept and j in kept}
    assert {(index[a], index[b]) for a, b in disc_pairs} == expected


def test_a_disc_of_too_few_grains_or_too_large_is_refused():
    bodies, walls, pairs = packing()
    with pytest.raises(GeometryError, match=f"fewer than the {MIN_GRAINS}"):
        brazilian_disc(bodies, walls, pairs, 10.0, DEPTH, MIN_AREA)  # about 78 grains
    with pytest.raises(GeometryError, match="must fit in the sample"):
        brazilian_disc(bodies, walls, pairs, SIDE + 0.5, DEPTH, MIN_AREA)


def test_bts_is_twice_the_peak_force_over_pi_d():
    diameter = 12.0
    displacement = np.linspace(0.0, 0.06, 301)
    # A linear rise to 0.042 at 0.04 d, a drop, a residual: the peak is 0.042.
    force = np.where(displacement <= 0.04, 1.05 * displacement, 0.01)
    assert tensile_strength(force, diameter) == pytest.approx(2 * 0.042 / (np.pi * 12.0),
                                                              rel=1e-12)
    stress = splitting_stress(force, diameter)
    series = {"strain": displacement / diameter, "force": force, "stress_top": stress,
              "stress_bottom": stress}
    attrs = {"test_kind": "brazilian", "diameter": diameter, "flat_angle": 0.2,
             "n_disc_grains": 150}
    summary = report_labtests.test_summary(series, attrs)
    assert summary["peak_force"] == pytest.approx(0.042, rel=1e-12)
    assert summary["tensile_strength"] == pytest.approx(0.084 / (12 * np.pi), rel=1e-12)
    assert summary["peak_displacement"] == pytest.approx(0.04, rel=1e-12)


def test_a_disc_packing_keeps_whole_discs_between_platens_that_touch_them():
    """Disc grains cannot be cut: those inside the flats stay whole, the platens touch the
    highest and the lowest of them."""
    _, walls, pairs = packing()
    rng = np.random.default_rng(5)
    gx, gy = np.meshgrid(np.arange(SIDE), np.arange(SIDE))
    center = np.column_stack((gx.ravel() + 0.5, gy.ravel() + 0.5))
    center += rng.uniform(-0.02, 0.02, size=center.shape)
    radii = rng.uniform(0.35, 0.5, SIDE * SIDE)
    discs = bodies_from_shapes(list(radii), center, 0.0)
    disc, platens, _, index = brazilian_disc(discs, walls, pairs, 15.0, DEPTH, MIN_AREA)
    np.testing.assert_array_equal(disc.radius_bound, radii[index])
    np.testing.assert_array_equal(disc.center, center[index])
    top = disc.center[:, 1] + disc.radius_bound
    bottom = disc.center[:, 1] - disc.radius_bound
    assert platens.point[WALL_TOP, 1] == top.max()
    assert platens.point[WALL_BOTTOM, 1] == bottom.min()
