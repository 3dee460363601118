"""The Brazilian test: a disc cut from the packing, split between two flat rigid platens.

Specimen (``brazilian_disc``). The disc of diameter D (``test.diameter``; null: the largest that
the sample holds with one grain's margin, min(W, H) − 1 d) is centred on the sample. Its grains
are those whose centre lies inside it; each is cut (shapely) to the circle, drawn as a regular
RIM_SEGMENTS-gon, so that the rim is smooth as the walls' faces are, then to the band
``smoothing.depth`` inside the highest and lowest points of the cut disc (the top and bottom of
the circle, unless a pore lies there), where the platens bear on flat faces, as the pack stage
smooths the sample at its walls. A grain that keeps less than ``smoothing.min_area_fraction``
of its area is dropped (pack step 5's rule); a disc grain cannot be cut, and is kept whole if
it lies between the flats. The grains take their cut shapes (new centroid, mass and inertia;
body frames aligned with the world) and the bonded pairs of bonds.h5 whose two grains are kept
are bonded again with the cohesion parameters, from the new centres: the paste is set in the
disc as cut. The platens are the top and bottom walls, moved onto the flats (they touch the
disc, gap 0; for a disc packing, onto its highest and lowest grains); the lateral walls are
removed.

Loading: the top platen down at ``loading.velocity``, the bottom one fixed. With F the normal
force of a platen (per unit thickness), the splitting tensile stress at the disc's centre of
the elastic solution for two opposite line loads (Hertz; ISRM 1978 suggested method) is

    σ_t = 2 F / (π D),    BTS = 2 F_peak / (π D),

recorded as ``stress_top`` and ``stress_bottom``, so that the peak of the stress series is the
BTS; strain = platen displacement / D. Flats of half-angle α (sin α = flat width / D) lower the
centre stress by the factor (sin 2α − α) / α of Hondros (1959) for a load spread over the arc
2α; ``flat_angle`` in load.h5 gives 2α, and the BTS is not corrected for it (2.5% at 2α = 16°).
"""

from __future__ import annotations

import numpy as np
import shapely

from granfrac.cohesion.parameters import build_bonds
from granfrac.config import Config
from granfrac.errors import GeometryError
from granfrac.geometry.clip import clip_to_band, clip_to_disc
from granfrac.geometry.polygon import bodies_from_shapes, polygon_properties
from granfrac.io.bonds import BondsFile
from granfrac.io.load import Specimen
from granfrac.io.pack import PackFile
from granfrac.nscd.engine import Engine
from granfrac.stages.labtests import Scene, drive_walls
from granfrac.stages.sample import box_size
from granfrac.state import (DISC, WALL_BOTTOM, WALL_LEFT, WALL_RIGHT, WALL_TOP, Bodies, BondSet,
                            Walls, box_walls)

# Sides of the regular polygon that draws the rim: its chords lie within
# R (1 − cos(π / 128)) = 3e-4 R of the circle.
RIM_SEGMENTS = 128
# The fewest grains a disc may hold. The splitting stress 2F / (πD) is the centre value of the
# elastic solution of a continuous disc: the crack must start in a zone of many grains, away
# from the crushed ones under the platens. With 100 grains (some 11 across at φ = 0.84) the
# centre third of the diameter is still about 4 grains wide; below, a platen's one or two
# grains and the rim's broken neighbourhoods decide the force, not the tension across the disc.
MIN_GRAINS = 100
# A vertex lies on a platen when it is this close to it (in d): the flats are cut exactly on the
# platens' lines, so this only absorbs round-off.
ON_PLATEN_TOL = 1e-9
# The default diameter leaves this margin (in d) to the sample's narrower side.
DEFAULT_MARGIN = 1.0


def splitting_stress(force, diameter: float):
    """σ_t = 2 F / (π D), F the platen force per unit thickness (Hertz; ISRM 1978)."""
    return 2.0 * np.asarray(force, dtype=np.float64) / (np.pi * diameter)


def tensile_strength(force, diameter: float) -> float:
    """BTS = 2 F_peak / (π D) of a platen force series ``force`` (per unit thickness)."""
    return float(splitting_stress(np.max(force), diameter))


def default_diameter(walls: Walls) -> float:
    """The largest disc the sample holds with DEFAULT_MARGIN: min(W, H) − 1 d."""
    return min(box_size(walls)) - DEFAULT_MARGIN


def brazilian_disc(bodies: Bodies, walls: Walls, pairs: np.ndarray, diameter: float,
                   flat_depth: float, min_area_fraction: float, label: str = ""):
    """The Brazilian specimen cut from a packing (module docstring).

    bodies, walls : the packing (pack.h5). pairs : (P, 2) its bonded pairs. diameter : D.
    flat_depth : depth of the flats under the platens. label : how messages name the diameter
    (default ``test.diameter = D``). Returns (bodies, walls, pairs, index):
    the disc's grains, the platens (top and bottom; the lateral walls inactive), the bonded
    pairs among the kept grains in their new numbering, and ``index`` (n,) the row of each kept
    grain in ``bodies``. GeometryError if D exceeds the sample, the flats take all of it, or
    fewer than MIN_GRAINS grains remain.
    """
    label = label or f"test.diameter = {diameter:g}"
    width, height = box_size(walls)
    if diameter > min(width, height):
        raise GeometryError(f"{label}: the Brazilian disc must fit in the sample, "
                            f"{width:.3g} × {height:.3g} d (at most {min(width, height):.3g})")
    radius = 0.5 * diameter
    if flat_depth >= radius:
        raise GeometryError(f"smoothing.depth = {flat_depth:g} leaves nothing of a disc of "
                            f"diameter {diameter:g} between its flats")
    x0, x1 = walls.point[WALL_LEFT, 0], walls.point[WALL_RIGHT, 0]
    y0, y1 = walls.point[WALL_BOTTOM, 1], walls.point[WALL_TOP, 1]
    centre = np.array([0.5 * (x0 + x1), 0.5 * (y0 + y1)])
    rim = shapely.Point(centre).buffer(radius, quad_segs=RIM_SEGMENTS // 4)
    inside = np.flatnonzero(np.linalg.norm(bodies.center - centre, axis=1) < radius)
    # The rim first; then the flats, ``flat_depth`` inside the disc's highest and lowest points
    # (a pore may lie where the circle is highest), so that each platen meets a cut face.
    shapes = {i: float(bodies.radius_bound[i]) if bodies.kind[i] == DISC
              else clip_to_disc(bodies.world_polygon(i), rim) for i in inside}
    shapes = {i: shape for i, shape in shapes.items() if shape is not None}
    low, high = _vertical_extent(shapes, bodies.center)
    y_lo, y_hi = low + flat_depth, high - flat_depth
    cuts, centers, kept = [], [], []
    for i, shape in shapes.items():
        if np.ndim(shape) == 0:
            # A disc cannot be cut: it stays whole if it lies between the flats.
            if y_lo <= bodies.center[i, 1] - shape and bodies.center[i, 1] + shape <= y_hi:
                cuts.append(shape)
                centers.append(bodies.center[i])
                kept.append(i)
            continue
        cut = clip_to_band(shape, y_lo, y_hi)
        if cut is None:
            continue
        area, centroid, _ = polygon_properties(cut)
        if area < min_area_fraction * np.pi * bodies.radius_eq[i] ** 2:
            continue
        cuts.append(cut)
        centers.append(centroid)
        kept.append(i)
    if len(kept) < MIN_GRAINS:
        raise GeometryError(
            f"{label}: the Brazilian disc holds {len(kept)} grains, fewer "
            f"than the {MIN_GRAINS} it needs (about 11 across: the splitting stress 2F/(πD) "
            f"is that of a continuous disc, and with fewer grains the ones under the platens "
            f"decide the force); use a larger diameter or a larger packing")
    density = float(bodies.mass[0] / (np.pi * bodies.radius_eq[0] ** 2))
    disc = bodies_from_shapes(cuts, np.array(centers), 0.0, density)
    index = np.array(kept, dtype=np.int64)
    # On the disc: the flats of the cut polygons, or the discs' tops and bottoms without them.
    low, high = _vertical_extent(dict(zip(kept, cuts)), bodies.center)
    platens = box_walls(centre[0] - radius, centre[0] + radius, low, high)
    platens.active[[WALL_LEFT, WALL_RIGHT]] = False
    return disc, platens, _renumber(pairs, index, bodies.n), index


def _vertical_extent(shapes: dict, center: np.ndarray) -> tuple[float, float]:
    """Lowest and highest y of grains given as world polygons or disc radii (by row)."""
    ys = [center[i, 1] + np.array([-shape, shape]) if np.ndim(shape) == 0 else shape[:, 1]
          for i, shape in shapes.items()]
    ys = np.concatenate(ys)
    return float(ys.min()), float(ys.max())


def _renumber(pairs: np.ndarray, index: np.ndarray, n: int) -> np.ndarray:
    """The pairs whose two grains are in ``index``, numbered by their place in it."""
    new = np.full(n, -1, dtype=np.int64)
    new[index] = np.arange(index.size)
    pairs = new[np.asarray(pairs, dtype=np.int64).reshape(-1, 2)]
    return pairs[(pairs >= 0).all(axis=1)]


def bonded_pairs(bonds: BondSet) -> np.ndarray:
    """(P, 2) the grains of each bonded pair, in pair order (one row per pair)."""
    _, first = np.unique(bonds.pair, return_index=True)
    return np.column_stack((bonds.i[first], bonds.j[first]))


def flat_angle(bodies: Bodies, walls: Walls, diameter: float) -> float:
    """2α, the angle that the top flat subtends at the centre: sin α = flat width / D, the
    flat width being the extent of the grain vertices that lie on the top platen."""
    y = walls.point[WALL_TOP, 1]
    polygons = [bodies.world_polygon(i) for i in range(bodies.n) if bodies.kind[i] != DISC]
    corners = np.concatenate(polygons) if polygons else np.zeros((0, 2))
    on = corners[np.abs(corners[:, 1] - y) <= ON_PLATEN_TOL, 0]
    if on.size < 2:
        return 0.0
    return float(2.0 * np.arcsin(min(np.ptp(on) / diameter, 1.0)))


class Brazilian:
    """The disc between the platens; stresses σ_t = 2F / (πD) on each platen."""

    kind = "brazilian"

    def __init__(self, config: Config, pack: PackFile, bonded: BondsFile):
        diameter = config.test.diameter
        label = ""
        if diameter is None:
            diameter = default_diameter(pack.walls)
            label = f"test.diameter = null (the default min(W, H) − 1 = {diameter:.3g} d)"
        s = config.smoothing
        disc, platens, pairs, index = brazilian_disc(pack.bodies, pack.walls,
                                                     bonded_pairs(bonded.bonds), diameter,
                                                     s.depth, s.min_area_fraction, label)
        c = config.cohesion
        bonds = build_bonds(pairs, disc.center, disc.angle, disc.mass, disc.radius_eq, c.E,
                            c.nu, c.sigma_r, c.R_over_r, c.damping_ratio)
        self.diameter = diameter
        self.velocity = config.loading.velocity
        self.scene = Scene(disc, platens, bonds, diameter, diameter)
        self.specimen = Specimen(walls=platens, bodies=disc, bonds=bonds, grain_index=index)
        self.flat_angle = flat_angle(disc, platens, diameter)

    def start(self, engine: Engine) -> None:
        drive_walls(engine, self.velocity)

    def control(self, engine: Engine) -> None:
        """Nothing to do: the platens have prescribed velocities."""

    def measures(self, engine: Engine) -> dict[str, float]:
        force = engine.wall_normal_forces()
        stress = splitting_stress(force[[WALL_TOP, WALL_BOTTOM]], self.diameter)
        return dict(stress_top=float(stress[0]), stress_bottom=float(stress[1]),
                    force=0.5 * float(force[WALL_TOP] + force[WALL_BOTTOM]))

    def control_stress(self, values: dict[str, float]) -> float:
        return 0.5 * (values["stress_top"] + values["stress_bottom"])

    def attrs(self) -> dict:
        return dict(test_kind=self.kind, diameter=self.diameter, flat_angle=self.flat_angle,
                    n_disc_grains=self.scene.bodies.n)
