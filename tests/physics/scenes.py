"""Small scenes for the physics tests: grains and walls built with the package's constructors."""

import numpy as np

from granfrac.geometry.polygon import bodies_from_shapes, regular_polygon
from granfrac.nscd.engine import Engine, StepParameters
from granfrac.state import Walls

# A regular pentagon of circumradius R lies on one face when its first vertex is at -126°:
# the bottom edge joins the vertices at -126° and -54°, at height -R cos 36° from the centre.
FLAT_DOWN = -0.7 * np.pi


def flat_pentagon_height(circumradius: float) -> float:
    return circumradius * np.cos(np.pi / 5)


def floor(y: float = 0.0) -> Walls:
    return Walls(point=np.array([[0.0, y]]), normal=np.array([[0.0, 1.0]]),
                 velocity=np.zeros((1, 2)), active=np.ones(1, dtype=bool))


def no_walls() -> Walls:
    return Walls(point=np.zeros((0, 2)), normal=np.zeros((0, 2)), velocity=np.zeros((0, 2)),
                 active=np.zeros(0, dtype=bool))


def pentagon(circumradius: float = 0.5, angle: float = FLAT_DOWN) -> np.ndarray:
    return regular_polygon(5, circumradius, angle)


def engine(shapes, centers, walls, **params) -> Engine:
    """An engine on grains given as vertex arrays (polygons) or radii (discs)."""
    bodies = bodies_from_shapes(shapes, np.asarray(centers, dtype=float), 0.0)
    return Engine(bodies, walls, StepParameters(**params))
