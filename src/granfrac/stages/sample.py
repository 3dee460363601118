"""Operations on a whole sample between the pack phases: shapes, smoothing, units, measures."""

from __future__ import annotations

import numpy as np
import shapely

from granfrac.config import Particles, Smoothing
from granfrac.geometry.clip import clip_to_band
from granfrac.geometry.polygon import bodies_from_shapes, polygon_properties, regular_polygon
from granfrac.geometry.shapes import irregular_polygons
from granfrac.state import (DISC, WALL_BOTTOM, WALL_LEFT, WALL_RIGHT, WALL_TOP, Bodies, Walls,
                            box_walls)

# A vertex lies on a wall when it is this close to it (relative to d): the clipped faces are
# set exactly on the cut line, so this only absorbs round-off.
ON_WALL_TOL = 1e-9
# A cut too sparse to carry the load goes deeper by this step (in d), down to MAX_DEPTH.
DEPTH_STEP = 0.05
MAX_DEPTH = 1.0


def n_vertices(particles: Particles) -> int:
    """Vertices of the grains' regular polygon (0 for discs)."""
    return {"pentagon": 5, "polygon": particles.n_vertices, "disc": 0}[particles.shape]


def grain_shapes(radius: np.ndarray, particles: Particles,
                 rng: np.random.Generator) -> tuple[list, np.ndarray]:
    """The grain that replaces each deposited disc of ``radius`` (N,), in the disc's frame, and
    its orientation (N,): the regular polygon inscribed in the disc, an irregular polygon
    inscribed in it (geometry.shapes), or the disc itself (its radius).

    All polygons share ``particles.orientation``, or each takes a uniform random angle (over
    the symmetry angle 2π/n of a regular n-gon, over 2π for irregular grains).
    """
    if particles.shape == "disc":
        return [float(r) for r in radius], np.zeros(radius.size)
    n = n_vertices(particles) if particles.shape != "irregular" else 1
    if particles.orientation == "random":
        angle = rng.uniform(0.0, 2.0 * np.pi / n, radius.size)
    else:
        angle = np.full(radius.size, float(particles.orientation))
    if particles.shape == "irregular":
        return irregular_polygons(radius, particles, rng), angle
    return [regular_polygon(n, r) for r in radius], angle


def grain_areas(radius: np.ndarray, shapes: list, particles: Particles) -> np.ndarray:
    """(N,) area of each grain of ``grain_shapes``: n R² sin(2π/n) / 2 for a regular n-gon,
    π R² for a disc, the shoelace area of an irregular grain."""
    if particles.shape == "irregular":
        return np.array([polygon_properties(s)[0] for s in shapes])
    n = n_vertices(particles)
    if n == 0:
        return np.pi * radius**2
    return 0.5 * n * radius**2 * np.sin(2.0 * np.pi / n)


def discs_to_polygons(discs: Bodies, shapes: list, angle: np.ndarray,
                      particles: Particles) -> Bodies:
    """Replace each disc by its grain of ``grain_shapes``, placed in the disc: a regular polygon
    on the disc's centre, an irregular grain with its centroid where it lies in the disc."""
    if particles.shape == "disc":
        return discs.copy()
    center = discs.center.copy()
    if particles.shape == "irregular":
        for i, shape in enumerate(shapes):
            c, s = np.cos(angle[i]), np.sin(angle[i])
            center[i] += np.array([[c, -s], [s, c]]) @ polygon_properties(shape)[1]
    return bodies_from_shapes(shapes, center, angle, particles.density)


def box_size(walls: Walls) -> tuple[float, float]:
    """(width, height) between the left/right and bottom/top walls."""
    width = walls.point[WALL_RIGHT, 0] - walls.point[WALL_LEFT, 0]
    height = walls.point[WALL_TOP, 1] - walls.point[WALL_BOTTOM, 1]
    return float(width), float(height)


def solid_fraction(bodies: Bodies, walls: Walls) -> tuple[float, float]:
    """(φ, aspect ratio): grain area / area between the four walls, and height / width."""
    width, height = box_size(walls)
    area = np.pi * np.sum(bodies.radius_eq**2)
    return float(area / (width * height)), float(height / width)


def smooth_at_walls(bodies: Bodies, walls: Walls, smoothing: Smoothing):
    """Clip the polygons at ``depth`` inside the top and bottom walls, then move those walls onto
    the cuts, so that the sample meets them with flat faces (the paper's Fig. 2a).

    A cut that would leave less than ``min_coverage`` of a wall's width covered by grain faces
    goes deeper, by DEPTH_STEP at a time (at most MAX_DEPTH): a loose sample (φ 0.60) meets a
    wall at 0.1 d with a few grains, and the load then goes through one grain. Grains keeping
    less than ``min_area_fraction`` of their area are dropped; discs are left as they are.
    Returns (bodies, walls, stats) with stats the counts of clipped and dropped grains, the
    depth of each cut and the share of each wall's width covered by grain faces lying on it.
    """
    outlines = _outlines(bodies)
    depth_bottom = _cut_depth(outlines, walls, WALL_BOTTOM, smoothing)
    depth_top = _cut_depth(outlines, walls, WALL_TOP, smoothing)
    y_min = walls.point[WALL_BOTTOM, 1] + depth_bottom
    y_max = walls.point[WALL_TOP, 1] - depth_top
    shapes, centers, angles, n_clipped = [], [], [], 0
    for i in range(bodies.n):
        if bodies.kind[i] == DISC:
            shapes.append(float(bodies.radius_bound[i]))
            centers.append(bodies.center[i])
            angles.append(0.0)
            continue
        world = bodies.world_polygon(i)
        cut = clip_to_band(world, y_min, y_max)
        if cut is None:
            continue
        if len(cut) != len(world) or not np.allclose(cut, world):
            n_clipped += 1
            if polygon_properties(cut)[0] < smoothing.min_area_fraction * np.pi * bodies.radius_eq[i] ** 2:
                continue
        # The cut in the body frame; its centroid becomes the grain's new centre.
        c, s = np.cos(bodies.angle[i]), np.sin(bodies.angle[i])
        local = (cut - bodies.center[i]) @ np.array([[c, -s], [s, c]])
        centroid = polygon_properties(local)[1]
        shapes.append(local)
        centers.append(bodies.center[i] + np.array([[c, -s], [s, c]]) @ centroid)
        angles.append(bodies.angle[i])
    density = float(bodies.mass[0] / (np.pi * bodies.radius_eq[0] ** 2))
    smoothed = bodies_from_shapes(shapes, np.array(centers), np.array(angles), density)
    walls = walls.copy()
    walls.point[WALL_BOTTOM, 1] = y_min
    walls.point[WALL_TOP, 1] = y_max
    width, _ = box_size(walls)
    stats = dict(n_clipped=n_clipped, n_dropped=bodies.n - smoothed.n,
                 smoothing_depth_bottom=depth_bottom, smoothing_depth_top=depth_top,
                 wall_coverage_bottom=_coverage(smoothed, y_min) / width,
                 wall_coverage_top=_coverage(smoothed, y_max) / width)
    return smoothed, walls, stats


def _outlines(bodies: Bodies) -> np.ndarray:
    """The grains as shapely geometries in the world frame (discs as 64-gons)."""
    shapes = [shapely.Point(bodies.center[i]).buffer(bodies.radius_bound[i], 16)
              if bodies.kind[i] == DISC else shapely.Polygon(bodies.world_polygon(i))
              for i in range(bodies.n)]
    return np.array(shapes, dtype=object)


def _cut_depth(outlines: np.ndarray, walls: Walls, wall: int, smoothing: Smoothing) -> float:
    """Depth of the cut at ``wall``: ``smoothing.depth``, deepened until the grains' chords on
    the cut line cover ``smoothing.min_coverage`` of the width (smooth_at_walls)."""
    width, _ = box_size(walls)
    x0, x1 = walls.point[WALL_LEFT, 0], walls.point[WALL_RIGHT, 0]
    inward = walls.normal[wall, 1]
    depth = smoothing.depth
    while depth < MAX_DEPTH:
        y = walls.point[wall, 1] + inward * depth
        chords = shapely.intersection(outlines, shapely.LineString([(x0, y), (x1, y)]))
        if shapely.length(chords).sum() >= smoothing.min_coverage * width:
            break
        depth += DEPTH_STEP
    return float(depth)


def _coverage(bodies: Bodies, y: float) -> float:
    """Total length of grain edges lying on the line of height y."""
    length = 0.0
    for i in range(bodies.n):
        if bodies.kind[i] == DISC:
            continue
        p = bodies.world_polygon(i)
        on = np.abs(p[:, 1] - y) <= ON_WALL_TOL
        nxt = np.roll(on, -1)
        edges = on & nxt
        length += float(np.sum(np.abs(np.roll(p[:, 0], -1) - p[:, 0])[edges]))
    return length


def rescale_to_units(bodies: Bodies, walls: Walls) -> tuple[Bodies, Walls]:
    """Scale lengths so that the mean equivalent diameter is 1, and the density so that the
    mean mass is 1 (DESIGN §2 units); the grains keep their shapes and relative masses."""
    scale = 1.0 / np.mean(2.0 * bodies.radius_eq)
    out = bodies.copy()
    area = np.pi * (bodies.radius_eq * scale) ** 2
    density_ratio = (bodies.n / area.sum()) / (bodies.mass / (np.pi * bodies.radius_eq**2))
    out.center *= scale
    out.vertices *= scale
    out.radius_eq *= scale
    out.radius_bound *= scale
    out.mass = area * (bodies.n / area.sum())
    out.inertia = bodies.inertia * density_ratio * scale**4
    scaled_walls = walls.copy()
    scaled_walls.point *= scale
    scaled_walls.velocity *= scale
    return out, scaled_walls


def tiled(bodies: Bodies, walls: Walls, n_x: int, n_y: int) -> tuple[Bodies, Walls]:
    """A packed sample repeated ``n_x`` × ``n_y`` times side by side and on top of itself, as
    bodies at rest and a box of four walls around them (larger scenes for benchmarks: the
    tiles' faces against one another are those that lay against the walls)."""
    width, height = box_size(walls)
    origin = np.array([walls.point[WALL_LEFT, 0], walls.point[WALL_BOTTOM, 1]])
    shifts = [np.array([ix * width, iy * height]) - origin
              for ix in range(n_x) for iy in range(n_y)]
    shapes = [bodies.radius_eq[i] if bodies.kind[i] == DISC else bodies.polygon(i)
              for i in range(bodies.n)] * len(shifts)
    centres = np.vstack([bodies.center + shift for shift in shifts])
    density = float(bodies.mass[0] / (np.pi * bodies.radius_eq[0]**2))  # area = π r_eq²
    tiles = bodies_from_shapes(shapes, centres, np.tile(bodies.angle, len(shifts)), density)
    return tiles, box_walls(0.0, n_x * width, 0.0, n_y * height)
