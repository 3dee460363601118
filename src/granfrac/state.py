"""Struct-of-arrays containers of the engine, and the conventions that every module keeps.

Conventions (set here, once):

- Units are the dimensionless ones of DESIGN §2: mean grain mass 1, mean equivalent diameter 1,
  paste Young's modulus 1, time scale t0 = sqrt(m / (E d)). 2D bodies have unit thickness.
- A *row* is a rigid body of the scene. Grains take rows ``0 .. n_bodies-1``; walls take the last
  ``n_walls`` rows, with zero inverse mass and inertia and a prescribed velocity, so that the
  solver treats every interaction in the same way (walls are bodies that forces cannot move).
- Generalised coordinates per row are ``q = (x, y, angle)`` and ``v = (vx, vy, omega)``.
- Polygon vertices are counter-clockwise in the body frame, centroid at the origin; ragged
  vertex lists are one flat ``(M, 2)`` array plus ``vertex_offsets`` of length ``n_bodies + 1``
  (a disc has no vertices: its two offsets are equal).
- A wall is the straight line through its row's ``(x, y)`` with a fixed unit ``normal`` that
  points into the sample: grains live on the side ``(p - point) . normal > 0``.
- A gap is negative when the bodies overlap. An interaction joins rows ``i`` and ``j``; its
  normal points from ``i`` to ``j`` (from the wall to the grain); the tangent is
  ``t = (-n_y, n_x)``. Impulses over a step are stored, not forces; ``+r`` acts on ``j`` and
  ``-r`` on ``i``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

DISC = 0
POLYGON = 1

WALL_BOTTOM, WALL_TOP, WALL_LEFT, WALL_RIGHT = 0, 1, 2, 3
WALL_NAMES = ("bottom", "top", "left", "right")


@dataclass
class Bodies:
    """The grains: shape, mass properties and state, one entry per grain."""

    kind: np.ndarray  # (N,) int64, DISC or POLYGON
    center: np.ndarray  # (N, 2) float64, centre of mass in the world frame
    angle: np.ndarray  # (N,) float64, rotation of the body frame
    velocity: np.ndarray  # (N, 2) float64
    omega: np.ndarray  # (N,) float64, angular velocity
    mass: np.ndarray  # (N,) float64
    inertia: np.ndarray  # (N,) float64, moment of inertia about the centre of mass
    radius_eq: np.ndarray  # (N,) float64, radius of the disc of the same area
    radius_bound: np.ndarray  # (N,) float64, largest distance from the centre to the outline
    vertex_offsets: np.ndarray  # (N + 1,) int64
    vertices: np.ndarray  # (M, 2) float64, body frame

    @property
    def n(self) -> int:
        return int(self.center.shape[0])

    def polygon(self, i: int) -> np.ndarray:
        """Body-frame vertices of grain ``i`` (empty for a disc)."""
        return self.vertices[self.vertex_offsets[i] : self.vertex_offsets[i + 1]]

    def world_polygon(self, i: int) -> np.ndarray:
        """World-frame vertices of grain ``i``."""
        c, s = np.cos(self.angle[i]), np.sin(self.angle[i])
        local = self.polygon(i)
        return self.center[i] + local @ np.array([[c, s], [-s, c]])

    def copy(self) -> "Bodies":
        return Bodies(**{k: np.array(v, copy=True) for k, v in self.__dict__.items()})


@dataclass
class Walls:
    """Rigid straight walls with a prescribed velocity (forces never move them)."""

    point: np.ndarray  # (W, 2) float64, a point of the line
    normal: np.ndarray  # (W, 2) float64, unit normal pointing into the sample
    velocity: np.ndarray  # (W, 2) float64, prescribed
    active: np.ndarray  # (W,) bool, a removed wall takes part in nothing

    @property
    def n(self) -> int:
        return int(self.point.shape[0])

    def copy(self) -> "Walls":
        return Walls(**{k: np.array(v, copy=True) for k, v in self.__dict__.items()})


def box_walls(x_min: float, x_max: float, y_min: float, y_max: float) -> Walls:
    """The four walls of a rectangular box, in the order bottom, top, left, right."""
    point = np.array([[0.5 * (x_min + x_max), y_min], [0.5 * (x_min + x_max), y_max],
                      [x_min, 0.5 * (y_min + y_max)], [x_max, 0.5 * (y_min + y_max)]])
    normal = np.array([[0.0, 1.0], [0.0, -1.0], [1.0, 0.0], [-1.0, 0.0]])
    return Walls(point=point, normal=normal, velocity=np.zeros((4, 2)),
                 active=np.ones(4, dtype=bool))


@dataclass
class BondSet:
    """Cohesive interactions (DESIGN §3), one row per interaction: two rows per bonded pair in 2D.

    ``point_i`` and ``point_j`` are the cohesion points in the body frames of ``i`` and ``j``.
    ``delta`` is the current relative displacement (Δn, Δt) in the interaction's frame and
    ``broken`` is irreversible.
    """

    i: np.ndarray  # (B,) int64
    j: np.ndarray  # (B,) int64
    pair: np.ndarray  # (B,) int64, index of the bonded pair
    point_i: np.ndarray  # (B, 2)
    point_j: np.ndarray  # (B, 2)
    l0: np.ndarray  # (B,)
    S: np.ndarray  # (B,)
    kn: np.ndarray  # (B,)
    kt: np.ndarray  # (B,)
    cn: np.ndarray  # (B,)
    ct: np.ndarray  # (B,)
    dn_max: np.ndarray  # (B,)
    dt_max: np.ndarray  # (B,)
    delta: np.ndarray = field(default=None)  # (B, 2)
    broken: np.ndarray = field(default=None)  # (B,) bool

    def __post_init__(self) -> None:
        n = self.i.shape[0]
        if self.delta is None:
            self.delta = np.zeros((n, 2))
        if self.broken is None:
            self.broken = np.zeros(n, dtype=bool)

    @property
    def n(self) -> int:
        return int(self.i.shape[0])
