"""Mass properties of convex polygons and discs, and the constructors of :class:`state.Bodies`.

2D bodies have unit thickness, so a mass is ``density × area`` and a moment of inertia is
``density × polar second moment of area``. Polygons are counter-clockwise; the shoelace sums
below run over the edges ``(p_k, p_{k+1})`` with ``c_k = x_k y_{k+1} − x_{k+1} y_k``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from granfrac.errors import GeometryError
from granfrac.state import DISC, POLYGON, Bodies

# Most vertices a polygon may have: the narrow phase packs two vertex indices in 12 bits.
MAX_VERTICES = 64
# A vertex nearer than this, relative to the polygon's size, to the line through its neighbours
# (or to a neighbour) is dropped: the narrow phase needs strictly convex polygons.
DEGENERATE_TOL = 1e-12


def polygon_properties(vertices: np.ndarray,
                       density: float = 1.0) -> tuple[float, np.ndarray, float]:
    """Area, centroid and moment of inertia about the centroid of a counter-clockwise polygon.

    A = ½ Σ c_k,   C = Σ (p_k + p_{k+1}) c_k / (6A),
    J_O = Σ c_k (x_k² + x_k x_{k+1} + x_{k+1}² + y_k² + y_k y_{k+1} + y_{k+1}²) / 12,
    I = density (J_O − A |C|²), the sums taken about the vertex mean O for accuracy.

    Raises ``GeometryError`` if the polygon is clockwise or degenerate (area <= 0).
    """
    p = np.asarray(vertices, dtype=np.float64)
    origin = p.mean(axis=0)
    x, y = (p - origin).T
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    c = x * yn - xn * y
    area = 0.5 * c.sum()
    if not area > 0.0:
        raise GeometryError(
            f"polygon area must be positive (counter-clockwise vertices), got {area:g}")
    cx = ((x + xn) * c).sum() / (6.0 * area)
    cy = ((y + yn) * c).sum() / (6.0 * area)
    polar = (c * (x * x + x * xn + xn * xn + y * y + y * yn + yn * yn)).sum() / 12.0
    inertia = density * (polar - area * (cx * cx + cy * cy))
    return float(area), origin + np.array([cx, cy]), float(inertia)


def disc_properties(radius: float, density: float = 1.0) -> tuple[float, float]:
    """Area π r² and moment of inertia about the centre, density × π r⁴ / 2 (= m r² / 2)."""
    area = np.pi * radius * radius
    return float(area), float(0.5 * density * area * radius * radius)


def regular_polygon(n_vertices: int, circumradius: float, angle: float = 0.0) -> np.ndarray:
    """(n, 2) vertices of the regular polygon inscribed in the disc of radius ``circumradius``.

    Centred at the origin, counter-clockwise, first vertex at polar angle ``angle``.
    Its area is n R² sin(2π/n) / 2.
    """
    if n_vertices < 3:
        raise GeometryError(f"a polygon needs at least 3 vertices, got {n_vertices}")
    theta = angle + 2.0 * np.pi * np.arange(n_vertices) / n_vertices
    return circumradius * np.column_stack([np.cos(theta), np.sin(theta)])


def drop_degenerate_vertices(vertices: np.ndarray, tol: float) -> np.ndarray | None:
    """Remove, one at a time, any vertex within ``tol`` of the line through its two neighbours
    (a repeated vertex is the extreme case). ``None`` if fewer than 3 vertices remain."""
    ring = list(np.asarray(vertices, dtype=np.float64))
    while len(ring) >= 3:
        flat = [k for k in range(len(ring))
                if _height(ring[k - 1], ring[k], ring[(k + 1) % len(ring)]) <= tol]
        if not flat:
            return np.array(ring)
        del ring[flat[0]]
    return None


def _height(prev: np.ndarray, here: np.ndarray, nxt: np.ndarray) -> float:
    """Distance from ``here`` to the line through ``prev`` and ``nxt`` (to ``prev`` if they
    coincide)."""
    chord, offset = nxt - prev, here - prev
    length = np.hypot(*chord)
    if length == 0.0:
        return float(np.hypot(*offset))
    return float(abs(chord[0] * offset[1] - chord[1] * offset[0]) / length)


def equivalent_radius(area):
    """Radius of the disc of the same area, sqrt(area / π) (scalar or array)."""
    return np.sqrt(np.asarray(area, dtype=np.float64) / np.pi)


def bounding_radius(vertices: np.ndarray) -> float:
    """Largest distance from the origin (the body's centre) to a vertex."""
    return float(np.sqrt((np.asarray(vertices, dtype=np.float64) ** 2).sum(axis=1).max()))


def bodies_from_polygons(polygons: Sequence[np.ndarray], center: np.ndarray,
                         angle=0.0, density: float = 1.0) -> Bodies:
    """Polygonal grains at rest.

    ``polygons`` are convex, counter-clockwise vertex arrays in any frame; each loses its
    (nearly) collinear or repeated vertices and is re-centred on its centroid to become its body
    frame. ``center`` (N, 2) is where each centroid is placed in the world and ``angle`` (scalar
    or (N,)) the rotation of each body frame. A polygon that is not convex, or has fewer than 3
    or more than MAX_VERTICES vertices left, raises ``GeometryError``.
    """
    return bodies_from_shapes(list(polygons), center, angle, density)


def bodies_from_discs(radius, center: np.ndarray, density: float = 1.0) -> Bodies:
    """Disc grains at rest, of radii ``radius`` (N,) centred at ``center`` (N, 2)."""
    return bodies_from_shapes([float(r) for r in np.atleast_1d(radius)], center, 0.0, density)


def bodies_from_shapes(shapes: Sequence[np.ndarray | float], center: np.ndarray,
                       angle=0.0, density: float = 1.0) -> Bodies:
    """Grains at rest from a mixed list: a vertex array is a polygon, a number a disc radius.

    See :func:`bodies_from_polygons` for the frames; ``angle`` is ignored for discs (set to 0).
    """
    n = len(shapes)
    center = np.asarray(center, dtype=np.float64).reshape(n, 2).copy()
    angle = np.broadcast_to(np.asarray(angle, dtype=np.float64), (n,)).copy()
    kind = np.empty(n, dtype=np.int64)
    area = np.empty(n)
    inertia = np.empty(n)
    radius_bound = np.empty(n)
    counts = np.zeros(n, dtype=np.int64)
    local = []
    for i, shape in enumerate(shapes):
        if np.ndim(shape) == 0:
            kind[i], angle[i] = DISC, 0.0
            area[i], inertia[i] = disc_properties(float(shape), density)
            radius_bound[i] = float(shape)
            continue
        vertices = _clean_polygon(i, shape)
        kind[i] = POLYGON
        area[i], centroid, inertia[i] = polygon_properties(vertices, density)
        body_frame = vertices - centroid
        radius_bound[i] = bounding_radius(body_frame)
        counts[i] = len(body_frame)
        local.append(body_frame)
    offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    return Bodies(
        kind=kind, center=center, angle=angle,
        velocity=np.zeros((n, 2)), omega=np.zeros(n),
        mass=density * area, inertia=inertia, radius_eq=equivalent_radius(area),
        radius_bound=radius_bound, vertex_offsets=offsets,
        vertices=np.concatenate(local) if local else np.zeros((0, 2)),
    )



def _clean_polygon(i: int, shape) -> np.ndarray:
    """Polygon ``i`` without degenerate vertices, checked convex and of an allowed size."""
    vertices = np.asarray(shape, dtype=np.float64).reshape(-1, 2)
    size = np.ptp(vertices, axis=0).max() if len(vertices) else 0.0
    clean = drop_degenerate_vertices(vertices, DEGENERATE_TOL * size)
    count = 0 if clean is None else len(clean)
    if not 3 <= count <= MAX_VERTICES:
        raise GeometryError(f"polygon {i} has {count} distinct, non-collinear vertices, "
                            f"allowed 3..{MAX_VERTICES}")
    if not _turns_left(clean):
        raise GeometryError(f"polygon {i} is not convex with counter-clockwise vertices")
    return clean


def _turns_left(vertices: np.ndarray) -> bool:
    """True if the boundary turns left at every vertex: (p_k − p_{k−1}) × (p_{k+1} − p_k) > 0."""
    edge = np.roll(vertices, -1, axis=0) - vertices
    before = np.roll(edge, 1, axis=0)
    return bool(np.all(before[:, 0] * edge[:, 1] - before[:, 1] * edge[:, 0] > 0.0))
