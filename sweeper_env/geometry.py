"""Pure geometry over numpy arrays: tangents between circles, exact distances of points, segments and arcs.

Arcs are (centre (.., 2), radius (..), start angle (..), signed sweep (..)) with positive sweep counter-clockwise.
Every function broadcasts over leading dimensions and keeps no state.
"""

from __future__ import annotations

import numpy as np

from sweeper_env import kernels
from sweeper_env.spatial import BoxGrid, ranges

TWO_PI = 2.0 * np.pi


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def norm(a: np.ndarray) -> np.ndarray:
    return np.hypot(a[..., 0], a[..., 1])


def unit(angle: np.ndarray) -> np.ndarray:
    angle = np.asarray(angle, dtype=float)
    return np.stack([np.cos(angle), np.sin(angle)], axis=-1)


def sweep(angle_from: np.ndarray, angle_to: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """Angle (radians, in [0, 2 pi)) turned going from ``angle_from`` to ``angle_to`` in ``direction`` (+1 ccw)."""
    return np.mod((np.asarray(angle_to) - np.asarray(angle_from)) * direction, TWO_PI)


def bitangents(c1, r1, d1, c2, r2, d2):
    """The line leaving circle 1 (rotating ``d1``) and arriving on circle 2 (rotating ``d2``) tangentially.

    ``d`` is +1 for counter-clockwise, -1 for clockwise; a radius of 0 is a point. Returns
    (tangent point on 1 (.., 2), tangent point on 2 (.., 2), unit direction (.., 2), ok (..)) where ``ok`` is
    False where no such line exists (one circle inside the other).
    """
    c1, c2 = np.asarray(c1, float), np.asarray(c2, float)
    delta = c2 - c1
    dist = norm(delta)
    k = np.asarray(d2, float) * r2 - np.asarray(d1, float) * r1
    safe = np.where(dist > 0, dist, 1.0)
    a = k / safe
    ok = (np.abs(a) <= 1.0 + 1e-12) & (dist > 0)
    a = np.clip(a, -1.0, 1.0)
    b = np.sqrt(1.0 - a * a)
    e = delta / safe[..., None]
    e_perp = np.stack([-e[..., 1], e[..., 0]], axis=-1)
    n = a[..., None] * e + b[..., None] * e_perp  # left normal of the direction of travel
    u = np.stack([n[..., 1], -n[..., 0]], axis=-1)
    t1 = c1 - (np.asarray(d1, float) * r1)[..., None] * n
    t2 = c2 - (np.asarray(d2, float) * r2)[..., None] * n
    ok = ok & (b * dist > 1e-12)
    return t1, t2, u, ok


def point_segment_distance(p, a, b):
    p, a, b = np.asarray(p, float), np.asarray(a, float), np.asarray(b, float)
    ab = b - a
    denom = np.sum(ab * ab, axis=-1)
    t = np.sum((p - a) * ab, axis=-1) / np.where(denom > 0, denom, 1.0)
    t = np.clip(t, 0.0, 1.0)
    return norm(p - (a + t[..., None] * ab))


def segment_segment_distance(p0, p1, q0, q1):
    """Exact distance between segments p0-p1 and q0-q1 (0 where they cross)."""
    d = np.minimum(
        np.minimum(point_segment_distance(p0, q0, q1), point_segment_distance(p1, q0, q1)),
        np.minimum(point_segment_distance(q0, p0, p1), point_segment_distance(q1, p0, p1)),
    )
    o1 = cross(p1 - p0, q0 - p0)
    o2 = cross(p1 - p0, q1 - p0)
    o3 = cross(q1 - q0, p0 - q0)
    o4 = cross(q1 - q0, p1 - q0)
    crossing = (o1 * o2 < 0) & (o3 * o4 < 0)
    return np.where(crossing, 0.0, d)


def _on_arc(angle, start, sweep_signed, tol=1e-12):
    """Whether ``angle`` lies on the arc from ``start`` turning ``sweep_signed`` (radians)."""
    direction = np.where(sweep_signed >= 0, 1.0, -1.0)
    return np.mod((angle - start) * direction, TWO_PI) <= np.abs(sweep_signed) + tol


def arc_point(center, radius, angle):
    return np.asarray(center, float) + np.asarray(radius, float)[..., None] * unit(angle)


def point_arc_distance(p, center, radius, start, sweep_signed):
    p, center = np.asarray(p, float), np.asarray(center, float)
    radius = np.asarray(radius, float)
    rel = p - center
    angle = np.arctan2(rel[..., 1], rel[..., 0])
    radial = np.abs(norm(rel) - radius)
    e0 = arc_point(center, radius, start)
    e1 = arc_point(center, radius, start + sweep_signed)
    ends = np.minimum(norm(p - e0), norm(p - e1))
    return np.where(_on_arc(angle, start, sweep_signed), np.minimum(radial, ends), ends)


def arc_segment_distance(center, radius, start, sweep_signed, q0, q1):
    """Exact distance between an arc and the segment q0-q1 (0 where they meet)."""
    center, q0, q1 = np.asarray(center, float), np.asarray(q0, float), np.asarray(q1, float)
    radius = np.asarray(radius, float)
    start = np.asarray(start, float)
    sweep_signed = np.asarray(sweep_signed, float)
    e0 = arc_point(center, radius, start)
    e1 = arc_point(center, radius, start + sweep_signed)
    best = np.minimum(point_segment_distance(e0, q0, q1), point_segment_distance(e1, q0, q1))
    best = np.minimum(best, point_arc_distance(q0, center, radius, start, sweep_signed))
    best = np.minimum(best, point_arc_distance(q1, center, radius, start, sweep_signed))
    # Interior critical point: the foot of the centre on the segment, seen along the radius.
    qd = q1 - q0
    length_sq = np.sum(qd * qd, axis=-1)
    safe_len = np.where(length_sq > 0, length_sq, 1.0)
    t_foot = np.sum((center - q0) * qd, axis=-1) / safe_len
    foot = q0 + t_foot[..., None] * qd
    rel = foot - center
    h = norm(rel)
    foot_angle = np.arctan2(rel[..., 1], rel[..., 0])
    interior = (t_foot >= 0) & (t_foot <= 1) & (h > 0) & _on_arc(foot_angle, start, sweep_signed)
    best = np.where(interior, np.minimum(best, np.abs(h - radius)), best)
    # Crossings of the segment with the circle that lie on the arc.
    half = np.sqrt(np.maximum(radius * radius - h * h, 0.0) / safe_len)
    meets = (h <= radius) & (length_sq > 0)
    for t in (t_foot - half, t_foot + half):
        pt = q0 + t[..., None] * qd
        rel_pt = pt - center
        ang = np.arctan2(rel_pt[..., 1], rel_pt[..., 0])
        hit = meets & (t >= 0) & (t <= 1) & _on_arc(ang, start, sweep_signed)
        best = np.where(hit, 0.0, best)
    return best


def arc_bounds_ok(center, radius, start, sweep_signed, bounds, tol=1e-9):
    """Whether each arc stays inside the rectangle ``bounds`` (xmin, ymin, xmax, ymax)."""
    center = np.asarray(center, float)
    radius = np.asarray(radius, float)
    start = np.asarray(start, float)
    sweep_signed = np.asarray(sweep_signed, float)
    x0, y0, x1, y1 = bounds
    ok = np.ones(np.broadcast(center[..., 0], radius, start, sweep_signed).shape, dtype=bool)
    for angle in (start, start + sweep_signed):
        p = arc_point(center, radius, angle)
        ok &= (p[..., 0] >= x0 - tol) & (p[..., 0] <= x1 + tol) & (p[..., 1] >= y0 - tol) & (p[..., 1] <= y1 + tol)
    # The extreme points of the circle (east, north, west, south) bound the arc where the arc covers them.
    for angle, axis, limit, sign in ((0.0, 0, x1, 1), (np.pi / 2, 1, y1, 1), (np.pi, 0, x0, -1), (1.5 * np.pi, 1, y0, -1)):
        covered = _on_arc(np.full_like(start, angle), start, sweep_signed)
        extreme = center[..., axis] + sign * radius
        ok &= ~covered | (sign * (extreme - limit) <= tol)
    return ok


# --- distances to a scene's obstacles --------------------------------------------------------------------


def _reduce_edges(values: np.ndarray, scene) -> np.ndarray:
    """Min over each polygon's edges: (.., E) -> (.., n_obstacles), circles' columns left at +inf."""
    starts, _, owner = scene.edges
    out = np.full(values.shape[:-1] + (len(scene.obstacles),), np.inf)
    if len(owner):
        firsts = np.flatnonzero(np.r_[True, owner[1:] != owner[:-1]])
        out[..., owner[firsts]] = np.minimum.reduceat(values, firsts, axis=-1)
    return out


def _inside_polygons(points: np.ndarray, scene) -> np.ndarray:
    """(N, n_obstacles) bool: point strictly inside each convex polygon (False for circle columns)."""
    starts, ends, owner = scene.edges
    side = cross(ends[None] - starts[None], points[:, None, :] - starts[None])  # (N, E), >0 left of edge
    firsts = np.flatnonzero(np.r_[True, owner[1:] != owner[:-1]]) if len(owner) else np.zeros(0, int)
    inside = np.zeros((len(points), len(scene.obstacles)), dtype=bool)
    if len(owner):
        inside[:, owner[firsts]] = np.minimum.reduceat(side, firsts, axis=1) > 0
    return inside


def _minimum_at_columns(out: np.ndarray, scene, centre_distances) -> None:
    """Fold the scene's discs into ``out`` (M, n_obstacles): distance to a disc is that to its centre - r."""
    centers, radii, owner = scene.disc_arrays
    if len(owner):
        d = np.maximum(centre_distances(centers) - radii[None], 0.0)
        for k, o in enumerate(owner):
            np.minimum(out[:, o], d[:, k], out=out[:, o])


def points_to_obstacles(scene, points: np.ndarray) -> np.ndarray:
    """Exact distance (N, n_obstacles) from each point to each obstacle; 0 inside."""
    points = np.asarray(points, float).reshape(-1, 2)
    starts, ends, _ = scene.edges
    out = _reduce_edges(point_segment_distance(points[:, None], starts[None], ends[None]), scene)
    out[_inside_polygons(points, scene)] = 0.0
    _minimum_at_columns(out, scene, lambda centers: norm(points[:, None] - centers[None]))
    return out


def point_clearances(scene, points: np.ndarray) -> np.ndarray:
    """Distance (N,) from each point to the nearest obstacle, 0 inside one (inf without obstacles)."""
    points = np.asarray(points, float).reshape(-1, 2)
    if not scene.obstacles:
        return np.full(len(points), np.inf)
    if kernels.AVAILABLE:
        k = kernel_arrays(scene)
        out = np.empty(len(points))
        kernels.signed_clearance(points[:, 0].copy(), points[:, 1].copy(), k[6], k[7], k[8], k[9], k[4], k[5],
                                 k[12], k[13], k[14], np.inf, out)
        return np.maximum(out, 0.0)
    return points_to_obstacles(scene, points).min(axis=1)


def segments_to_obstacles(scene, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Exact distance (M, n_obstacles) from each segment a-b to each obstacle; 0 where they meet."""
    a, b = np.asarray(a, float).reshape(-1, 2), np.asarray(b, float).reshape(-1, 2)
    starts, ends, _ = scene.edges
    out = _reduce_edges(segment_segment_distance(a[:, None], b[:, None], starts[None], ends[None]), scene)
    out[_inside_polygons(a, scene)] = 0.0
    _minimum_at_columns(out, scene, lambda centers: point_segment_distance(centers[None], a[:, None], b[:, None]))
    return out


def arcs_to_obstacles(scene, center, radius, start, sweep_signed) -> np.ndarray:
    """Exact distance (M, n_obstacles) from each arc to each obstacle; 0 where they meet."""
    center = np.asarray(center, float).reshape(-1, 2)
    radius = np.broadcast_to(np.asarray(radius, float), (len(center),))
    start = np.broadcast_to(np.asarray(start, float), (len(center),))
    sweep_signed = np.broadcast_to(np.asarray(sweep_signed, float), (len(center),))
    starts, ends, _ = scene.edges
    d = arc_segment_distance(
        center[:, None], radius[:, None], start[:, None], sweep_signed[:, None], starts[None], ends[None]
    )
    out = _reduce_edges(d, scene)
    out[_inside_polygons(arc_point(center, radius, start), scene)] = 0.0
    _minimum_at_columns(out, scene, lambda centers: point_arc_distance(
        centers[None], center[:, None], radius[:, None], start[:, None], sweep_signed[:, None]))
    return out


# --- broad-phase clearance tests (what the planner runs in its inner loops) ------------------------------


def _scene_arrays(scene):
    """Cached per-scene arrays: obstacle boxes (n, 2) x 2, edges (E, 2) x 2 with owner (E,), discs."""
    cache = scene.__dict__.get("_geometry_arrays")
    if cache is None:
        starts, ends, owner = scene.edges
        lo, hi = scene.bounding_boxes
        centers, radii, disc_owner = scene.disc_arrays
        firsts = np.flatnonzero(np.r_[True, owner[1:] != owner[:-1]]) if len(owner) else np.zeros(0, int)
        cache = (lo, hi, starts, ends, owner, centers, radii, disc_owner, firsts)
        scene.__dict__["_geometry_arrays"] = cache  # the scene is frozen; this is a derived cache
    return cache


def _inside_candidates(scene, points, i, e):
    """(item, polygon) among broad-phase pairs (item i, edge e) where the item's point lies strictly inside.

    Pairs come grouped by item then edge, so each (item, polygon) group is contiguous.
    """
    _, _, starts, ends, owner, _, _, _, _ = _scene_arrays(scene)
    if not len(i):
        return np.zeros(0, int), np.zeros(0, int)
    s, t = starts[e], ends[e]
    side = (t[:, 0] - s[:, 0]) * (points[i, 1] - s[:, 1]) - (t[:, 1] - s[:, 1]) * (points[i, 0] - s[:, 0])
    key = i * len(scene.obstacles) + owner[e]
    first = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
    inside = np.minimum.reduceat(side, first) > 0
    return i[first][inside], owner[e[first]][inside]


#: Below this many item x obstacle pairs, testing every pair beats the grid's bookkeeping.
DENSE_PAIRS = 20_000


def _scene_grid(scene) -> BoxGrid:
    """The scene's obstacle boxes in a grid of cells about one obstacle in size (cached on the scene)."""
    grid = scene.__dict__.get("_geometry_grid")
    if grid is None:
        lo, hi = _scene_arrays(scene)[:2]
        x0, y0, x1, y1 = scene.bounds
        grid = BoxGrid(lo, hi, np.sqrt((x1 - x0) * (y1 - y0) / len(lo)))
        scene.__dict__["_geometry_grid"] = grid
    return grid


def _broadphase(scene, lo, hi, cutoff):
    """Candidate pairs: (item, edge) for polygon edges and (item, disc) whose boxes come within ``cutoff``.

    Pairs come in order of item, each polygon's edges together (the order of obstacles within an item may
    differ between the dense test and the grid; no caller depends on it).
    """
    olo, ohi, _, _, owner, _, _, disc_owner, _ = _scene_arrays(scene)
    if len(lo) * len(olo) <= DENSE_PAIRS:
        near = np.all(lo[:, None] <= ohi[None] + cutoff, axis=2) & np.all(hi[:, None] >= olo[None] - cutoff, axis=2)
        item_e, edge = np.nonzero(near[:, owner]) if len(owner) else (np.zeros(0, int), np.zeros(0, int))
        item_d, disc = np.nonzero(near[:, disc_owner]) if len(disc_owner) else (np.zeros(0, int), np.zeros(0, int))
        return item_e, edge, item_d, disc
    item, obst = _scene_grid(scene).near(lo, hi, cutoff)
    n_edges = np.bincount(owner, minlength=len(olo))
    n_discs = np.bincount(disc_owner, minlength=len(olo))
    which, edge = ranges(np.cumsum(n_edges)[obst] - n_edges[obst], n_edges[obst])
    which_d, disc = ranges(np.cumsum(n_discs)[obst] - n_discs[obst], n_discs[obst])
    return item[which], edge, item[which_d], disc


def points_in_obstacles(scene, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where points lie in or on obstacles: (point, obstacle) index pairs, in order, exactly where
    :func:`points_to_obstacles` is 0 (the same arithmetic, on the broad phase's pairs only).
    """
    points = np.asarray(points, float).reshape(-1, 2)
    if not len(points) or not scene.obstacles:
        return np.zeros(0, int), np.zeros(0, int)
    _, _, starts, ends, owner, centers, radii, disc_owner, _ = _scene_arrays(scene)
    # A hair of cutoff keeps a point that rounding puts on an edge from slipping just outside its box.
    i, e, j, k = _broadphase(scene, points, points, 1e-9)
    on_edge = point_segment_distance(points[i], starts[e], ends[e]) == 0
    inside = _inside_candidates(scene, points, i, e)
    in_disc = np.maximum(norm(points[j] - centers[k]) - radii[k], 0.0) == 0
    point = np.concatenate([i[on_edge], inside[0], j[in_disc]])
    obstacle = np.concatenate([owner[e[on_edge]], inside[1], disc_owner[k[in_disc]]])
    pair = np.unique(point * len(scene.obstacles) + obstacle)  # a vertex lies on two edges of its polygon
    return pair // len(scene.obstacles), pair % len(scene.obstacles)


def obstacle_distances_at(scene, obstacle: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Signed distance from each point to the obstacle paired with it (negative inside: minus the depth)."""
    _, _, starts, ends, owner, centers, radii, disc_owner, _ = _scene_arrays(scene)
    n = len(scene.obstacles)
    out = np.full(len(obstacle), np.inf)
    n_edges = np.bincount(owner, minlength=n)
    pair, edge = ranges((np.cumsum(n_edges) - n_edges)[obstacle], n_edges[obstacle])
    if len(pair):
        q = points[pair]
        dist = point_segment_distance(q, starts[edge], ends[edge])
        along = ends[edge] - starts[edge]
        depth = cross(along, q - starts[edge]) / norm(along)  # > 0 left of the CCW edge: inside
        group = np.flatnonzero(np.r_[True, pair[1:] != pair[:-1]])
        inside_depth = np.minimum.reduceat(depth, group)
        out[pair[group]] = np.where(inside_depth > 0, -inside_depth, np.minimum.reduceat(dist, group))
    n_discs = np.bincount(disc_owner, minlength=n)
    pair, disc = ranges((np.cumsum(n_discs) - n_discs)[obstacle], n_discs[obstacle])
    if len(pair):
        np.minimum.at(out, pair, norm(points[pair] - centers[disc]) - radii[disc])
    return out


def _point_segment_dist2(px, py, ax, ay, dx, dy, inv_len2):
    """Squared distance from points to segments a + t (dx, dy), flat component arrays (hot loop)."""
    t = ((px - ax) * dx + (py - ay) * dy) * inv_len2
    np.clip(t, 0.0, 1.0, out=t)
    ex = px - ax - t * dx
    ey = py - ay - t * dy
    return ex * ex + ey * ey


def _segment_pair_distance(a, b, c, e):
    """Exact distance between segment pairs a-b and c-e, (M, 2) each, in component form."""
    ax, ay, bx, by = a[:, 0], a[:, 1], b[:, 0], b[:, 1]
    cx, cy, ex, ey = c[:, 0], c[:, 1], e[:, 0], e[:, 1]
    ux, uy, vx, vy = bx - ax, by - ay, ex - cx, ey - cy
    lu, lv = ux * ux + uy * uy, vx * vx + vy * vy
    iu = np.divide(1.0, lu, out=np.zeros_like(lu), where=lu > 0)
    iv = np.divide(1.0, lv, out=np.zeros_like(lv), where=lv > 0)
    d2 = np.minimum(
        np.minimum(_point_segment_dist2(ax, ay, cx, cy, vx, vy, iv), _point_segment_dist2(bx, by, cx, cy, vx, vy, iv)),
        np.minimum(_point_segment_dist2(cx, cy, ax, ay, ux, uy, iu), _point_segment_dist2(ex, ey, ax, ay, ux, uy, iu)),
    )
    o1 = ux * (cy - ay) - uy * (cx - ax)
    o2 = ux * (ey - ay) - uy * (ex - ax)
    o3 = vx * (ay - cy) - vy * (ax - cx)
    o4 = vx * (by - cy) - vy * (bx - cx)
    d2[(o1 * o2 < 0) & (o3 * o4 < 0)] = 0.0
    return np.sqrt(d2)


def kernel_arrays(scene):
    """The scene's arrays in the compiled kernels' layout (cached on the scene, like _scene_arrays)."""
    cache = scene.__dict__.get("_kernel_arrays")
    if cache is None:
        lo, hi, starts, ends, owner, centers, radii, disc_owner, _ = _scene_arrays(scene)
        n = len(scene.obstacles)
        count, dcount = np.bincount(owner, minlength=n), np.bincount(disc_owner, minlength=n)
        cache = (lo[:, 0].copy(), lo[:, 1].copy(), hi[:, 0].copy(), hi[:, 1].copy(), np.cumsum(count) - count, count,
                 starts[:, 0].copy(), starts[:, 1].copy(), ends[:, 0].copy(), ends[:, 1].copy(),
                 np.cumsum(dcount) - dcount, dcount, centers[:, 0].copy(), centers[:, 1].copy(), radii.copy())
        scene.__dict__["_kernel_arrays"] = cache
    return cache


def min_clearance_segments(scene, a, b, cutoff):
    """Distance from each segment a-b (M, 2) to the nearest obstacle, exact below ``cutoff`` (else >= cutoff)."""
    a, b = np.asarray(a, float).reshape(-1, 2), np.asarray(b, float).reshape(-1, 2)
    out = np.full(len(a), np.inf)
    if not len(a) or not scene.obstacles:
        return out
    if kernels.AVAILABLE:
        kernels.clearance(0, np.hstack([a, b]), float(cutoff), *kernel_arrays(scene), out)
        return out
    _, _, starts, ends, _, centers, radii, _, _ = _scene_arrays(scene)
    i, e, j, k = _broadphase(scene, np.minimum(a, b), np.maximum(a, b), cutoff)
    if len(i):
        np.minimum.at(out, i, _segment_pair_distance(a[i], b[i], starts[e], ends[e]))
        out[_inside_candidates(scene, a, i, e)[0]] = 0.0  # wholly inside a polygon: no edge is crossed
    if len(j):
        np.minimum.at(out, j, np.maximum(point_segment_distance(centers[k], a[j], b[j]) - radii[k], 0.0))
    return out


def _arc_pair_distance(cx, cy, r, a0, sw, q0, q1):
    """Exact distance between arcs (component arrays) and segments q0-q1 (M, 2); see arc_segment_distance."""
    direction = np.where(sw >= 0, 1.0, -1.0)
    span = np.abs(sw) + 1e-12

    def on_arc(x, y):
        return np.mod((np.arctan2(y - cy, x - cx) - a0) * direction, TWO_PI) <= span

    e0x, e0y = cx + r * np.cos(a0), cy + r * np.sin(a0)
    e1x, e1y = cx + r * np.cos(a0 + sw), cy + r * np.sin(a0 + sw)
    ax, ay, bx, by = q0[:, 0], q0[:, 1], q1[:, 0], q1[:, 1]
    ux, uy = bx - ax, by - ay
    lu = ux * ux + uy * uy
    iu = np.divide(1.0, lu, out=np.zeros_like(lu), where=lu > 0)
    best = np.sqrt(np.minimum(_point_segment_dist2(e0x, e0y, ax, ay, ux, uy, iu), _point_segment_dist2(e1x, e1y, ax, ay, ux, uy, iu)))
    for px, py in ((ax, ay), (bx, by)):  # segment ends to the arc
        ends = np.sqrt(np.minimum((px - e0x) ** 2 + (py - e0y) ** 2, (px - e1x) ** 2 + (py - e1y) ** 2))
        radial = np.abs(np.hypot(px - cx, py - cy) - r)
        best = np.minimum(best, np.where(on_arc(px, py), np.minimum(radial, ends), ends))
    t = ((cx - ax) * ux + (cy - ay) * uy) * iu  # foot of the centre on the segment's line
    fx, fy = ax + t * ux, ay + t * uy
    h = np.hypot(fx - cx, fy - cy)
    interior = (t >= 0) & (t <= 1) & (h > 0) & on_arc(fx, fy)
    best = np.where(interior, np.minimum(best, np.abs(h - r)), best)
    half = np.sqrt(np.maximum(r * r - h * h, 0.0) * iu)
    meets = (h <= r) & (lu > 0)
    for tt in (t - half, t + half):  # crossings of the segment with the circle, on the arc
        hit = meets & (tt >= 0) & (tt <= 1) & on_arc(ax + tt * ux, ay + tt * uy)
        best = np.where(hit, 0.0, best)
    return best


def min_clearance_arcs(scene, center, radius, start, sweep_signed, cutoff):
    """Distance from each arc to the nearest obstacle, exact below ``cutoff`` (else >= cutoff)."""
    center = np.asarray(center, float).reshape(-1, 2)
    n = len(center)
    radius = np.broadcast_to(np.asarray(radius, float), (n,))
    start = np.broadcast_to(np.asarray(start, float), (n,))
    sweep_signed = np.broadcast_to(np.asarray(sweep_signed, float), (n,))
    out = np.full(n, np.inf)
    if not n or not scene.obstacles:
        return out
    if kernels.AVAILABLE:
        q = np.column_stack([center, radius, start, sweep_signed])
        kernels.clearance(1, q, float(cutoff), *kernel_arrays(scene), out)
        return out
    _, _, starts, ends, _, centers, radii, _, _ = _scene_arrays(scene)
    i, e, j, k = _broadphase(scene, center - radius[:, None], center + radius[:, None], cutoff)
    if len(i):
        d = _arc_pair_distance(center[i, 0], center[i, 1], radius[i], start[i], sweep_signed[i], starts[e], ends[e])
        np.minimum.at(out, i, d)
        out[_inside_candidates(scene, arc_point(center, radius, start), i, e)[0]] = 0.0
    if len(j):
        d = point_arc_distance(centers[k], center[j], radius[j], start[j], sweep_signed[j]) - radii[k]
        np.minimum.at(out, j, np.maximum(d, 0.0))
    return out


def first_within(start, heading_rad, curvature, length, target, tol):
    """Arc length (<= ``length``) at which a line or arc first comes within ``tol`` of ``target``, or None.

    The motion starts at ``start`` with ``heading_rad`` and constant ``curvature`` (+ left).
    """
    px, py = float(start[0]) - float(target[0]), float(start[1]) - float(target[1])
    if px * px + py * py <= tol * tol:
        return 0.0
    ux, uy = np.cos(heading_rad), np.sin(heading_rad)
    if abs(curvature) < 1e-12:
        # |p + s u|^2 = tol^2  ->  s^2 + 2 (p.u) s + |p|^2 - tol^2 = 0
        b = px * ux + py * uy
        disc = b * b - (px * px + py * py - tol * tol)
        if disc < 0:
            return None
        s = -b - np.sqrt(disc)
        return float(s) if 0.0 <= s <= length else None
    r = 1.0 / abs(curvature)
    d = np.sign(curvature)
    cx, cy = -d * r * uy, d * r * ux  # centre relative to start, target at origin: c = p + r n
    cx, cy = px + cx, py + cy
    dist_c = np.hypot(cx, cy)
    # points of the circle at distance tol from the target: cos(phi - psi) = (r^2 + D^2 - tol^2) / (2 r D)
    if dist_c < 1e-15:
        return None if abs(r - tol) > 0 else 0.0
    cos_val = (r * r + dist_c * dist_c - tol * tol) / (2 * r * dist_c)
    if cos_val > 1:
        return None
    psi = np.arctan2(-cy, -cx)  # direction from the centre to the target
    half = np.arccos(max(cos_val, -1.0))
    a0 = np.arctan2(py - cy, px - cx)  # start's angle about the centre
    best = None
    for phi in (psi - half, psi + half):
        s = r * np.mod((phi - a0) * d, TWO_PI)
        if s <= length and (best is None or s < best):
            best = float(s)
    return best


def first_within_batch(start, heading_rad, curvature, length, target, tol) -> np.ndarray:
    """:func:`first_within` of N motions at once: (N,) arc lengths, ``inf`` where the target is not met."""
    start, target = np.asarray(start, float), np.asarray(target, float)
    heading_rad, curvature, length = (np.asarray(v, float) for v in (heading_rad, curvature, length))
    px, py = start[:, 0] - target[:, 0], start[:, 1] - target[:, 1]
    p2 = px * px + py * py
    out = np.full(len(px), np.inf)
    ux, uy = np.cos(heading_rad), np.sin(heading_rad)
    line = np.abs(curvature) < 1e-12
    with np.errstate(invalid="ignore", divide="ignore"):
        # lines: |p + s u|^2 = tol^2
        b = px * ux + py * uy
        disc = b * b - (p2 - tol * tol)
        s = -b - np.sqrt(disc)
        hit = line & (disc >= 0) & (s >= 0.0) & (s <= length)
        out[hit] = s[hit]
        # arcs: the circle's points at distance tol from the target, the first reached going round
        r = 1.0 / np.abs(curvature)
        d = np.sign(curvature)
        cx, cy = px + (-d * r * uy), py + d * r * ux
        dist_c = np.hypot(cx, cy)
        cos_val = (r * r + dist_c * dist_c - tol * tol) / (2 * r * dist_c)
        psi = np.arctan2(-cy, -cx)
        half = np.arccos(np.maximum(cos_val, -1.0))
        a0 = np.arctan2(py - cy, px - cx)
        arc = ~line & (dist_c >= 1e-15) & (cos_val <= 1)
        for phi in (psi - half, psi + half):
            s = r * np.mod((phi - a0) * d, TWO_PI)
            better = arc & (s <= length) & (s < out)
            out[better] = s[better]
        centred = ~line & (dist_c < 1e-15) & (np.abs(r - tol) == 0)
    out[centred] = 0.0
    out[p2 <= tol * tol] = 0.0
    return out
