"""Independent checks of planner output: shapely distances on dense samples, and visibility-graph brackets.

Nothing here imports the planner's geometry; it works from the scene's raw obstacle data.
"""

from __future__ import annotations

import math

import numpy as np
import shapely
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra


def shapely_obstacles(scene):
    """Each obstacle's convex polygon part (shapely) and disc parts, from its raw boundary data."""
    out = []
    for o in scene.obstacles:
        starts, _ = o.edges()
        if len(starts):
            out.append(("polygon", shapely.Polygon(starts)))
        for c, r in zip(*o.discs()):
            out.append(("circle", (np.asarray(c), float(r))))
    return out


def min_distance(scene, points: np.ndarray) -> float:
    """Smallest distance from any of ``points`` to any obstacle (shapely for polygons, exact for discs)."""
    pts = shapely.points(points)
    best = np.inf
    for kind, shape in shapely_obstacles(scene):
        if kind == "polygon":
            best = min(best, float(shapely.distance(shape, pts).min()))
        else:
            c, r = shape
            best = min(best, float((np.hypot(*(points - c).T) - r).min()))
    return best


def max_curvature(points: np.ndarray) -> float:
    """Largest turning angle per unit length between consecutive chords of a dense polyline."""
    d = np.diff(points, axis=0)
    length = np.hypot(d[:, 0], d[:, 1])
    keep = length > 1e-9
    d, length = d[keep], length[keep]
    heading = np.arctan2(d[:, 1], d[:, 0])
    turn = np.abs((np.diff(heading) + np.pi) % (2 * np.pi) - np.pi)
    return float(np.max(turn / ((length[1:] + length[:-1]) / 2), initial=0.0))


def inflated_polygon(obstacle, clearance: float, n: int, outer: bool) -> np.ndarray:
    """Polygon approximation of an obstacle grown by ``clearance``: inscribed (outer=False) or circumscribed.

    Arcs are replaced by chords (inscribed) or by tangent segments at radius r / cos(half step) (circumscribed).
    """
    starts, _ = obstacle.edges()
    if len(starts):
        v = np.asarray(starts, float)
        e = np.roll(v, -1, 0) - v
        normal = np.arctan2(-e[:, 0], e[:, 1])
        pts = []
        for i in range(len(v)):
            a0, a1 = normal[i - 1], normal[i]
            a1 = a0 + (a1 - a0) % (2 * np.pi)
            k = max(2, int(np.ceil((a1 - a0) / (2 * np.pi / n))) + 1)
            ang = np.linspace(a0, a1, k)
            r = clearance
            if outer:
                half = (ang[1] - ang[0]) / 2
                mid = (ang[:-1] + ang[1:]) / 2
                ang = np.r_[a0, mid, a1]
                rr = np.r_[r, np.full(len(mid), r / np.cos(half)), r]
                pts.append(v[i] + rr[:, None] * np.stack([np.cos(ang), np.sin(ang)], 1))
            else:
                pts.append(v[i] + r * np.stack([np.cos(ang), np.sin(ang)], 1))
        return np.concatenate(pts)
    (center,), (radius,) = obstacle.discs()
    r = radius + clearance
    ang = np.linspace(0, 2 * np.pi, n, endpoint=False)
    if outer:
        r = r / np.cos(np.pi / n)
    return np.asarray(center) + r * np.stack([np.cos(ang), np.sin(ang)], 1)


class VisibilityBound:
    """Shortest polyline length around polygon approximations of the inflated obstacles.

    ``outer=False`` (inscribed, shrunk a hair) gives a lower bound on the true shortest length; ``outer=True``
    (circumscribed, grown a hair) an upper bound, since its paths keep the clearance.
    """

    def __init__(self, scene, outer: bool, n: int = 48):
        eps = 1e-6
        polys = [shapely.Polygon(inflated_polygon(o, scene.clearance, n, outer)) for o in scene.obstacles]
        grown = [p.buffer(2 * eps if outer else -eps, join_style="mitre") for p in polys]
        # Lines may touch the polygons' vertices: test against a slightly smaller set than the vertices'.
        self.blockers = shapely.union_all([p.buffer(-eps, join_style="mitre") for p in grown])
        shapely.prepare(self.blockers)
        x0, y0, x1, y1 = scene.bounds
        verts = np.concatenate([np.asarray(p.exterior.coords)[:-1] for p in grown])
        inside = (verts[:, 0] >= x0) & (verts[:, 0] <= x1) & (verts[:, 1] >= y0) & (verts[:, 1] <= y1)
        self.verts = verts[inside]
        self.adj = self._edges(self.verts, self.verts)

    def _edges(self, A, B):
        """Lengths (len(A), len(B)) of the visible pairs, inf where the segment is blocked."""
        I, J = np.meshgrid(np.arange(len(A)), np.arange(len(B)), indexing="ij")
        I, J = I.ravel(), J.ravel()
        lines = shapely.linestrings(np.stack([A[I], B[J]], axis=1))
        blocked = shapely.intersects(self.blockers, lines)
        w = np.full((len(A), len(B)), np.inf)
        ok = ~blocked
        w[I[ok], J[ok]] = np.hypot(*(B[J[ok]] - A[I[ok]]).T)
        return w

    def length(self, start, goal) -> float:
        start, goal = np.asarray(start, float)[None], np.asarray(goal, float)[None]
        n = len(self.verts)
        full = np.full((n + 2, n + 2), np.inf)
        full[:n, :n] = self.adj
        full[n, :n] = self._edges(start, self.verts)[0]
        full[:n, n + 1] = self._edges(self.verts, goal)[:, 0]
        full[n, n + 1] = self._edges(start, goal)[0, 0]
        np.fill_diagonal(full, np.inf)
        full[~np.isfinite(full)] = 0  # csr: a zero entry is no edge here (no two distinct points coincide)
        return float(dijkstra(csr_matrix(full), directed=True, indices=n)[n + 1])


def assert_legal(scene, path, start, goal, heading=None):
    pts = path.sample(0.25)
    assert np.allclose(pts[0], start, atol=1e-9) and np.allclose(pts[-1], goal, atol=1e-9)
    assert min_distance(scene, pts) >= scene.clearance - 1e-6
    # tangent-continuous with every turn of radius >= the scene's: curvature of the dense polyline <= 1/r
    # (chords of a circle overestimate its curvature by (d/2)/sin(d/2), d the angle a chord spans: 3e-5 for
    # r = 10 at this spacing, 3e-4 for r = 3)
    d = 0.25 / scene.min_turn_radius
    assert max_curvature(pts) <= 1 / scene.min_turn_radius * (d / 2) / math.sin(d / 2) * (1 + 1e-4)
    x0, y0, x1, y1 = scene.bounds
    assert pts[:, 0].min() >= x0 - 1e-9 and pts[:, 1].min() >= y0 - 1e-9
    assert pts[:, 0].max() <= x1 + 1e-9 and pts[:, 1].max() <= y1 + 1e-9
    if heading is not None:  # the first chord turns from the heading by up to half the angle it spans
        first = pts[1] - pts[0]
        assert abs(math.remainder(math.atan2(first[1], first[0]) - heading, 2 * math.pi)) < d / 2 + 0.0075


def legal_time(path, v0=5.0):
    """Driving time computed here from the pieces' geometry and the problem's speed law."""
    t = 0.0
    for p in path.pieces:
        if hasattr(p, "radius"):
            t += p.radius * abs(p.sweep) * (1 + math.exp(10 - 0.1 * p.radius**2)) / v0
        else:
            t += np.hypot(*(p.end - p.start)) / v0
    return t
