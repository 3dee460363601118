"""Narrow phase: the contact manifold of one pair of bodies (DESIGN §3, contact detection).

Every kernel writes into caller-owned buffers and returns the number of contact points, 0, 1 or
2. A manifold has one unit ``normal`` (2,) pointing from body A to body B (from the wall to the
grain). Point ``k`` has a signed ``gap[k]`` (negative when overlapping), a world contact
point ``point[k]`` midway between the two surfaces, and an int64 ``feature[k]`` that stays the
same while the same features touch, for warm starting. Only points with ``gap <= alert`` are
reported. Polygons are world-frame vertex arrays, counter-clockwise and strictly convex (no
collinear vertices: ``bodies_from_shapes`` drops them), with at most ``MAX_VERTICES``.

Feature ids of polygon pairs name one vertex of each polygon, ``id = 64 · vertex_of_A +
vertex_of_B`` (< 4096), in the manner of Box2D v3: a point clipped from an incident edge is named
by the reference-face vertex and the incident vertex at its end of the overlap, so a face-on-face
contact keeps its two ids whichever polygon gives the reference face. A disc pair has one point,
which moves continuously over the disc, so its id is 0; a wall–polygon point is the vertex index.
"""

from __future__ import annotations

import math

from granfrac.geometry.polygon import MAX_VERTICES
from granfrac.jit import njit

# Ties between candidate reference faces are decided in favour of body A, of the earlier face, or
# of the edge that follows the support vertex, unless the other wins by more than TIE_REL × an
# edge length: rounding noise must not flip the choice between two equally good faces.
TIE_REL = 1e-10
# When overlapping, B's face becomes the reference only if its separation beats A's by more than
# FLIP_REL × the penetration depth as well: a stable choice, at the cost of a gap at most this
# fraction too deep.
FLIP_REL = 0.02


@njit(cache=True, inline="always")
def _max_face_separation(va, vb, stop):
    """Separating-axis test over the faces of A: returns (s, f, kept, h) with
    s = max_f min_j n_f · (b_j − a_f), f the face reaching it, kept the face preferred among
    those within the tie tolerance of s (the earliest), and h the longest edge of A.

    Face f joins a_f to a_{f+1}; its outward normal is n_f = (e_y, −e_x) / |e|. Stops early,
    with s > stop, as soon as one face separates the polygons by more than ``stop``.
    """
    na = va.shape[0]
    best = -math.inf
    face = 0
    kept_sep = -math.inf
    kept = 0
    longest = 0.0
    for f in range(na):
        g = f + 1 if f + 1 < na else 0
        ex = va[g, 0] - va[f, 0]
        ey = va[g, 1] - va[f, 1]
        length = math.sqrt(ex * ex + ey * ey)
        if length == 0.0:
            continue
        longest = max(longest, length)
        lowest = math.inf
        for j in range(vb.shape[0]):
            lowest = min(lowest, ey * (vb[j, 0] - va[f, 0]) - ex * (vb[j, 1] - va[f, 1]))
        sep = lowest / length
        if sep > kept_sep + TIE_REL * length:
            kept_sep = sep
            kept = f
        if sep > best:
            best = sep
            face = f
            if sep > stop:
                break
    return best, face, kept, longest


@njit(cache=True, inline="always")
def _closest_vertices(va, vb):
    """Indices (i, j) of the closest pair of vertices a_i, b_j, and their squared distance."""
    best = math.inf
    bi = 0
    bj = 0
    for i in range(va.shape[0]):
        for j in range(vb.shape[0]):
            dx = vb[j, 0] - va[i, 0]
            dy = vb[j, 1] - va[i, 1]
            d2 = dx * dx + dy * dy
            if d2 < best:
                best = d2
                bi = i
                bj = j
    return bi, bj, best


@njit(cache=True, inline="always")
def _inside_normal_cone(v, i, wx, wy):
    """True if the direction w points into the normal cone of the polygon at vertex i, more
    than TIE_REL rad away from its sides: w · (v_k − v_i) < −TIE_REL |w| |v_k − v_i| for both
    neighbours k (on a side, w is normal to an edge and the closest features include a face)."""
    n = v.shape[0]
    w2 = wx * wx + wy * wy
    for k in (i - 1 if i > 0 else n - 1, i + 1 if i + 1 < n else 0):
        ex = v[k, 0] - v[i, 0]
        ey = v[k, 1] - v[i, 1]
        dot = wx * ex + wy * ey
        if dot >= 0.0 or dot * dot <= TIE_REL * TIE_REL * w2 * (ex * ex + ey * ey):
            return False
    return True


@njit(cache=True, inline="always")
def _clip_manifold(ref, inc, face, ref_is_b, need_support, alert, gap, normal, point,
                   feature):
    """Face-based manifold: clip the incident edge of ``inc`` to the side planes of ``face`` of
    ``ref`` (Sutherland–Hodgman on one segment) and keep the points with separation <= alert.

    The incident edge is the one most anti-parallel to the reference normal n: it starts or ends
    at the support vertex of ``inc`` in the direction −n. A kept point P of the incident edge
    has gap n · (P − r_f) and contact point P − gap n / 2. ``ref_is_b`` says that ``ref`` is
    body B; the manifold normal is then −n, so that it points from A to B. With
    ``need_support``, a face whose side planes cut off the deepest point of ``inc`` (its
    support vertex, or an edge of the same depth) is refused: returns −1.
    """
    nr = ref.shape[0]
    ni = inc.shape[0]
    f1 = face + 1 if face + 1 < nr else 0
    tx = ref[f1, 0] - ref[face, 0]
    ty = ref[f1, 1] - ref[face, 1]
    length = math.sqrt(tx * tx + ty * ty)
    tx /= length
    ty /= length
    nx = ty
    ny = -tx

    support = 0
    lowest = math.inf
    for k in range(ni):
        h = nx * inc[k, 0] + ny * inc[k, 1]
        if h < lowest:
            lowest = h
            support = k
    before = support - 1 if support > 0 else ni - 1
    after = support + 1 if support + 1 < ni else 0
    # n · n_edge of the edges (before, support) and (support, after), n_edge = (e_y, −e_x)/|e|
    ex = inc[support, 0] - inc[before, 0]
    ey = inc[support, 1] - inc[before, 1]
    dot_before = (nx * ey - ny * ex) / math.sqrt(ex * ex + ey * ey)
    ex = inc[after, 0] - inc[support, 0]
    ey = inc[after, 1] - inc[support, 1]
    dot_after = (nx * ey - ny * ex) / math.sqrt(ex * ex + ey * ey)
    i1 = support
    if dot_before < dot_after - TIE_REL:
        i1 = before
    i2 = i1 + 1 if i1 + 1 < ni else 0

    # Tangential coordinates of the incident edge along the face (0 at r_face, length at r_f1).
    # u1 − u2 = −|e| n · n_edge > 0: the support vertex's normal cone holds −n, so one of its
    # edges has n · n_edge < 0. P(λ) = v1 + λ (v2 − v1) is clipped to 0 <= u(λ) <= length.
    u1 = tx * (inc[i1, 0] - ref[face, 0]) + ty * (inc[i1, 1] - ref[face, 1])
    u2 = tx * (inc[i2, 0] - ref[face, 0]) + ty * (inc[i2, 1] - ref[face, 1])
    lam_lo = max(0.0, (u1 - length) / (u1 - u2))
    lam_hi = min(1.0, u1 / (u1 - u2))
    # The clipped edge's extent along the face; within TIE_REL × length of zero (either sign,
    # as rounding may leave an edge that meets a side plane at one end just outside it) it is
    # one point; below that, the edge lies wholly past a side plane.
    extent = (lam_hi - lam_lo) * (u1 - u2)
    slack = TIE_REL * length
    if extent < -slack:
        return -1 if need_support else 0
    ends = 2
    if extent <= slack:
        ends = 1
        lam_lo = 0.5 * (lam_lo + lam_hi)
    # Separations are linear along the edge; the clipped part must keep the deepest one.
    sep1 = nx * (inc[i1, 0] - ref[face, 0]) + ny * (inc[i1, 1] - ref[face, 1])
    sep2 = nx * (inc[i2, 0] - ref[face, 0]) + ny * (inc[i2, 1] - ref[face, 1])
    deepest = lowest - (nx * ref[face, 0] + ny * ref[face, 1])
    kept = min(sep1 + lam_lo * (sep2 - sep1), sep1 + lam_hi * (sep2 - sep1))
    if need_support and kept > deepest + slack:
        return -1
    # Each end of the clipped edge is named by the reference vertex and the incident vertex at
    # that end of the overlap: the λ_lo end lies towards r_f1 and v1.
    count = 0
    for end in range(ends):
        lam = lam_lo if end == 0 else lam_hi
        sep = sep1 + lam * (sep2 - sep1)
        if sep > alert:
            continue
        px = inc[i1, 0] + lam * (inc[i2, 0] - inc[i1, 0])
        py = inc[i1, 1] + lam * (inc[i2, 1] - inc[i1, 1])
        ref_vertex = f1 if end == 0 else face
        inc_vertex = i1 if end == 0 else i2
        gap[count] = sep
        point[count, 0] = px - 0.5 * sep * nx
        point[count, 1] = py - 0.5 * sep * ny
        if ref_is_b:
            feature[count] = MAX_VERTICES * inc_vertex + ref_vertex
        else:
            feature[count] = MAX_VERTICES * ref_vertex + inc_vertex
        count += 1
    sign = -1.0 if ref_is_b else 1.0
    normal[0] = sign * nx
    normal[1] = sign * ny
    return count


@njit(cache=True, inline="always")
def _face_manifold(va, vb, fa, fb, ref_is_b, need_support, alert, gap, normal, point, feature):
    """The manifold on A's face fa, or on B's face fb if ``ref_is_b``. One call site: the
    clipping is inlined once here, not once per reference body (Numba's compile time)."""
    ref, inc, face = (vb, va, fb) if ref_is_b else (va, vb, fa)
    return _clip_manifold(ref, inc, face, ref_is_b, need_support, alert, gap, normal, point,
                          feature)


@njit(cache=True, inline="always")
def collide_polygons(va, vb, alert, gap, normal, point, feature):
    """Contact manifold of two convex polygons A and B, up to two points.

    va (na, 2), vb (nb, 2) world vertices, counter-clockwise, 3..MAX_VERTICES each; gap (2,),
    normal (2,), point (2, 2), feature (2,) int64 are outputs. Returns the number of points.

    Separating-axis test over the faces of both polygons: s = max face separation. As the
    distance d >= s, s > alert means no contact. When separated (s > 0), if the direction from
    the closest vertex a_i of A to the closest vertex b_j of B lies inside both normal cones,
    these vertices are the closest features: one point, gap = d = |b_j − a_i|, the normal
    along b_j − a_i. Otherwise (overlap, or a face among the closest features, s = d) a face
    reaching s is the reference face: A's unless B's is better by the tie tolerances, the
    earliest of a polygon's tied faces, or the strictly best face if that one cuts off the
    deepest incident point; the manifold is the incident edge clipped to it (its smallest gap
    is s, = d when separated).
    """
    sa, fa, fa_kept, ha = _max_face_separation(va, vb, alert)
    if sa > alert:
        return 0
    sb, fb, fb_kept, hb = _max_face_separation(vb, va, alert)
    if sb > alert:
        return 0
    s = max(sa, sb)
    tol = TIE_REL * max(ha, hb)
    if s > 0.0:
        i, j, d2 = _closest_vertices(va, vb)
        d = math.sqrt(d2)
        wx = vb[j, 0] - va[i, 0]
        wy = vb[j, 1] - va[i, 1]
        if _inside_normal_cone(va, i, wx, wy) and _inside_normal_cone(vb, j, -wx, -wy):
            if d > alert:
                return 0
            normal[0] = wx / d
            normal[1] = wy / d
            gap[0] = d
            point[0, 0] = 0.5 * (va[i, 0] + vb[j, 0])
            point[0, 1] = 0.5 * (va[i, 1] + vb[j, 1])
            feature[0] = MAX_VERTICES * i + j
            return 1
    else:
        tol += FLIP_REL * -s
    count = _face_manifold(va, vb, fa_kept, fb_kept, sb > sa + tol, True, alert, gap, normal,
                           point, feature)
    if count < 0:
        # A face preferred to a slightly better one may leave the incident polygon's deepest
        # vertex past its side planes (next to a nearly collinear face, or on the other body):
        # the strictly best face decides then.
        count = _face_manifold(va, vb, fa, fb, sb > sa, False, alert, gap, normal, point,
                               feature)
    return count


@njit(cache=True, inline="always")
def collide_polygon_disc(va, cb, rb, alert, gap, normal, point, feature):
    """Contact of a convex polygon A (va (na, 2) world vertices, counter-clockwise) and a disc B
    of centre cb (2,) and radius rb: at most one point, feature 0. Outputs as collide_polygons.

    With s = max_f n_f · (c − a_f) over the faces: if the centre is inside (s <= 0) the closest
    surface point is its projection on face f and the gap is s − r along n_f; otherwise the
    closest point q lies on face f or its end vertices, and the gap is |c − q| − r along c − q.
    """
    na = va.shape[0]
    s = -math.inf
    face = 0
    for f in range(na):
        g = f + 1 if f + 1 < na else 0
        ex = va[g, 0] - va[f, 0]
        ey = va[g, 1] - va[f, 1]
        length = math.sqrt(ex * ex + ey * ey)
        if length == 0.0:
            continue
        sep = (ey * (cb[0] - va[f, 0]) - ex * (cb[1] - va[f, 1])) / length
        if sep > s:
            s = sep
            face = f
    if s - rb > alert:
        return 0
    g = face + 1 if face + 1 < na else 0
    ex = va[g, 0] - va[face, 0]
    ey = va[g, 1] - va[face, 1]
    length = math.sqrt(ex * ex + ey * ey)
    nx = ey / length
    ny = -ex / length
    if s <= 0.0:
        qx = cb[0] - s * nx
        qy = cb[1] - s * ny
        dist = s
    else:
        lam = ((cb[0] - va[face, 0]) * ex + (cb[1] - va[face, 1]) * ey) / (length * length)
        lam = min(1.0, max(0.0, lam))
        qx = va[face, 0] + lam * ex
        qy = va[face, 1] + lam * ey
        dist = math.sqrt((cb[0] - qx) ** 2 + (cb[1] - qy) ** 2)
        if dist - rb > alert:
            return 0
        nx = (cb[0] - qx) / dist
        ny = (cb[1] - qy) / dist
    gap[0] = dist - rb
    normal[0] = nx
    normal[1] = ny
    point[0, 0] = qx + 0.5 * gap[0] * nx
    point[0, 1] = qy + 0.5 * gap[0] * ny
    feature[0] = 0
    return 1


@njit(cache=True, inline="always")
def collide_discs(ca, ra, cb, rb, alert, gap, normal, point, feature):
    """Contact of two discs (centres (2,), radii): gap = |cb − ca| − ra − rb along cb − ca, at
    most one point, feature 0. Concentric discs take the normal (1, 0)."""
    dx = cb[0] - ca[0]
    dy = cb[1] - ca[1]
    dist = math.sqrt(dx * dx + dy * dy)
    g = dist - ra - rb
    if g > alert:
        return 0
    if dist > 0.0:
        normal[0] = dx / dist
        normal[1] = dy / dist
    else:
        normal[0] = 1.0
        normal[1] = 0.0
    gap[0] = g
    point[0, 0] = ca[0] + (ra + 0.5 * g) * normal[0]
    point[0, 1] = ca[1] + (ra + 0.5 * g) * normal[1]
    feature[0] = 0
    return 1


@njit(cache=True, inline="always")
def collide_wall_polygon(wall_point, wall_normal, vb, alert, gap, normal, point, feature):
    """Contact of a wall (the line through wall_point (2,) with unit normal wall_normal (2,)
    pointing into the sample) and a polygon B (vb (nb, 2) world vertices).

    Up to the two vertices of smallest signed distance g = n · (b_k − wall_point), smallest first,
    with g <= alert; normal = wall_normal, contact point b_k − g n / 2, feature = k.
    """
    nx = wall_normal[0]
    ny = wall_normal[1]
    first = 0
    second = 0
    g_first = math.inf
    g_second = math.inf
    for k in range(vb.shape[0]):
        g = nx * (vb[k, 0] - wall_point[0]) + ny * (vb[k, 1] - wall_point[1])
        if g < g_first:
            second = first
            g_second = g_first
            first = k
            g_first = g
        elif g < g_second:
            second = k
            g_second = g
    normal[0] = nx
    normal[1] = ny
    count = 0
    for k, g in ((first, g_first), (second, g_second)):
        if g > alert:
            continue
        gap[count] = g
        point[count, 0] = vb[k, 0] - 0.5 * g * nx
        point[count, 1] = vb[k, 1] - 0.5 * g * ny
        feature[count] = k
        count += 1
    return count


@njit(cache=True, inline="always")
def collide_wall_disc(wall_point, wall_normal, cb, rb, alert, gap, normal, point, feature):
    """Contact of a wall (as in collide_wall_polygon) and a disc B: gap = n · (cb − wall_point)
    − rb, contact point cb − (rb + gap / 2) n, feature 0; at most one point."""
    nx = wall_normal[0]
    ny = wall_normal[1]
    g = nx * (cb[0] - wall_point[0]) + ny * (cb[1] - wall_point[1]) - rb
    if g > alert:
        return 0
    normal[0] = nx
    normal[1] = ny
    gap[0] = g
    point[0, 0] = cb[0] - (rb + 0.5 * g) * nx
    point[0, 1] = cb[1] - (rb + 0.5 * g) * ny
    feature[0] = 0
    return 1
