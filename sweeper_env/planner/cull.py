"""Broad-phase culling for the tangent graph's build: drop bitangent candidates that cannot be legal, cheaply.

Both culls only ever drop candidates the exact tests would reject, so the graph is the one the all-pairs build
gives. :func:`cone_candidates` keeps a pair of circles and a direction combination only where both tangent
points can lie in their vertices' normal cones: between two convex inflated obstacles that leaves the few
common tangents (2 outer, 2 inner), not every vertex against every vertex. :class:`OcclusionRaster` then drops
tangents that run through another obstacle's margin, by sampling them in a raster of cells known to be inside
some margin.
"""

from __future__ import annotations

import numpy as np

from sweeper_env import geometry
from sweeper_env.scene import Scene
from sweeper_env.spatial import ranges, rectangles

#: Slack of the cone prefilter (sine of an angle); the exact cone test allows 1e-9 rad, this is far looser.
CONE_SLACK = 1e-7
#: A blocked cell is this much nearer an obstacle than the clearance everywhere: far above rounding error.
MARGIN = 1e-6
#: Cells between a segment's samples at the finest: a margin thinner than that may slip between, costing speed.
STEP = 2.0
#: Scenes with fewer obstacles build faster without an occlusion raster (at 12 random ones 6 ms against 8,
#: at 24 27 ms against 17).
RASTER_MIN_OBSTACLES = 16
#: The raster's cells at most (a 4 MB boolean array).
RASTER_MAX_CELLS = 4_000_000
#: Pairs (of circles, or of cell and obstacle) handled at once: arrays this long stay in cache, and four
#: times longer ones run twice as slow.
CHUNK = 1 << 16


class _Side:
    """One end's circles of a chunk of pairs, set up to test radial directions a delta + b perp(delta) against
    their normal cones, where delta joins the pair's centres: four cross products serve every (a, b)."""

    def __init__(self, idx, dx, dy, fx, fy, tx, ty, full):
        fx, fy, tx, ty = fx[idx], fy[idx], tx[idx], ty[idx]
        # cross(from, r) and cross(r, to) are linear in r; these are their values at delta and perp(delta).
        self.from_delta, self.from_perp = fx * dy - fy * dx, fx * dx + fy * dy
        self.to_delta, self.to_perp = dx * ty - dy * tx, -(dx * tx + dy * ty)
        self.full = full[idx]

    def in_cone(self, a, b, slack):
        """Whether a delta - b perp(delta) and a delta + b perp(delta) lie in the cones (in that order), up to
        ``slack``.

        A polygon's vertex cone is narrower than pi: the wedge left of its first edge normal and right of its
        second. A disc's cone is the whole circle.
        """
        fa, fb = a * self.from_delta, b * self.from_perp
        ta, tb = a * self.to_delta, b * self.to_perp
        minus = self.full | ((fa - fb >= slack) & (ta - tb >= slack))
        plus = self.full | ((fa + fb >= slack) & (ta + tb >= slack))
        return minus, plus


def cone_candidates(centers: np.ndarray, radii: np.ndarray, cone_start: np.ndarray, cone_width: np.ndarray,
                    ids: np.ndarray) -> tuple[np.ndarray, ...]:
    """Tangent lines between circles ``ids`` whose tangent points may both lie in their normal cones.

    Returns (cf, df, ct, dt, t1, t2): from circle, its direction, to circle, its direction, and both tangent
    points (to rounding), one entry per line with cf < ct; the reverse line (ct, -dt, cf, -df) has the same
    tangent points and cone tests. Every candidate that passes the exact cone test is among them.
    """
    # Contiguous 1-D arrays: gathering from them is ten times faster than from columns of a 2-D one.
    cx, cy = np.ascontiguousarray(centers.T)
    cones = (np.cos(cone_start), np.sin(cone_start), np.cos(cone_start + cone_width), np.sin(cone_start + cone_width),
             cone_width > np.pi)
    ids = np.asarray(ids, int)
    # Circle ids[p] pairs with ids[p + 1:]; cut the rows into chunks of about CHUNK pairs.
    partners = len(ids) - 1 - np.arange(len(ids))
    bounds = np.searchsorted(np.cumsum(partners), np.arange(0, partners.sum(), CHUNK), side="right")
    out = []
    for r0, r1 in zip(bounds, np.append(bounds[1:], len(ids))):
        which, pos = ranges(np.arange(r0, r1) + 1, partners[r0:r1])
        i, j = ids[r0 + which], ids[pos]
        dx, dy = cx[j] - cx[i], cy[j] - cy[i]
        d2 = dx * dx + dy * dy
        side_i, side_j = _Side(i, dx, dy, *cones), _Side(j, dx, dy, *cones)
        slack = -CONE_SLACK * d2
        # Combination (d1, d2)'s line has left normal n = k delta + s perp(delta) (times dist^2), with
        # k = d2 r_j - d1 r_i and s = sqrt(dist^2 - k^2), and radial directions -d1 n at i and -d2 n at j:
        # a delta + b s perp(delta) with b = +-1. The two outer lines share k up to sign, the inner ones too.
        outer, inner = radii[j] - radii[i], radii[j] + radii[i]
        for k, a_i, a_j, combos in ((outer, -outer, -outer, ((1.0, 1.0, -1, -1), (-1.0, -1.0, 1, 1))),
                                    (inner, inner, -inner, ((1.0, -1.0, -1, 1), (-1.0, 1.0, 1, -1)))):
            s2 = d2 - k * k
            s = np.sqrt(np.maximum(s2, 0.0))
            # No line where one circle lies inside the other (the exact test needs |k| / dist <= 1 + 1e-12).
            exists = (s2 >= -1e-9 * d2) & (d2 > 0)
            in_i, in_j = side_i.in_cone(a_i, s, slack), side_j.in_cone(a_j, s, slack)
            for d1, d2_dir, b_i, b_j in combos:
                keep = np.flatnonzero(exists & in_i[b_i > 0] & in_j[b_j > 0])
                ci, cj, w = i[keep], j[keep], 1 / d2[keep]
                delta, perp = np.c_[dx[keep], dy[keep]], s[keep, None] * np.c_[-dy[keep], dx[keep]]
                t1 = centers[ci] + (radii[ci] * w)[:, None] * (a_i[keep, None] * delta + b_i * perp)
                t2 = centers[cj] + (radii[cj] * w)[:, None] * (a_j[keep, None] * delta + b_j * perp)
                out.append((ci, np.full(len(keep), d1), cj, np.full(len(keep), d2_dir), t1, t2))
    if not out:
        return (np.zeros(0, int), np.zeros(0), np.zeros(0, int), np.zeros(0), np.zeros((0, 2)), np.zeros((0, 2)))
    return tuple(np.concatenate(x) for x in zip(*out))


class OcclusionRaster:
    """Square cells over the bounds, marked where every point is nearer than ``clearance - MARGIN`` to an obstacle.

    A segment with a point in a marked cell comes too near that obstacle, so it is illegal; a segment whose
    samples miss every marked cell proves nothing and goes on to the exact check.
    """

    def __init__(self, scene: Scene, cell: float):
        self.scene = scene
        self.cell = float(cell)
        x0, y0, x1, y1 = scene.bounds
        self.origin = np.array([x0, y0], float)
        # One cell more than fits, so a point on the upper bounds (or a rounding error past them) has one.
        self.shape = np.floor(np.array([x1 - x0, y1 - y0]) / self.cell).astype(int) + 2
        # A cell's points lie within half its diagonal of its centre; distance is 1-Lipschitz.
        self.threshold = scene.clearance - MARGIN - self.cell * np.sqrt(0.5)
        self.blocked_cells = np.zeros(self.shape, bool)
        lo, hi = scene.bounding_boxes
        grow = max(self.threshold, 0.0)
        c0 = np.maximum(np.ceil((lo - grow - self.origin) / self.cell - 0.5), 0).astype(int)
        c1 = np.minimum(np.floor((hi + grow - self.origin) / self.cell - 0.5), self.shape - 1).astype(int)
        obstacles, xs, ys = rectangles(c0, c1)
        for start in range(0, len(obstacles), CHUNK):
            obstacle, cx, cy = (v[start:start + CHUNK] for v in (obstacles, xs, ys))
            centre = self.origin + (np.c_[cx, cy] + 0.5) * self.cell
            near = geometry.obstacle_distances_at(scene, obstacle, centre) < self.threshold
            self.blocked_cells[cx[near], cy[near]] = True

    def blocked(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Whether each segment a-b (M, 2), inside the bounds, has a sample in a marked cell.

        Samples come in van der Corput order (the midpoint, the quarter points, the eighth points, ...) until
        they are STEP cells apart: a long segment's marked cells are a good part of its length, so a
        blocked segment is caught in a few samples wherever its blockers are, and only the clear ones run on.
        """
        out = np.zeros(len(a), bool)
        x, y = ((a - self.origin) / self.cell).T
        dx, dy = ((b - a) / self.cell).T
        samples = np.hypot(dx, dy) / STEP  # how many fit STEP apart
        live = np.flatnonzero(samples > 1)
        x, y, dx, dy, samples = x[live], y[live], dx[live], dy[live], samples[live]
        cells, rows = self.blocked_cells.ravel(), self.shape[1]
        k = 1
        while len(live):
            f = _van_der_corput(k)
            hit = cells[(x + f * dx).astype(np.intp) * rows + (y + f * dy).astype(np.intp)]
            out[live[hit]] = True
            go = ~hit
            if k & (k + 1) == 0:  # k = 2^m - 1 samples so far: they are length / 2^m apart
                go &= samples > k + 1
            live, x, y, dx, dy, samples = live[go], x[go], y[go], dx[go], dy[go], samples[go]
            k += 1
        return out


def _van_der_corput(k: int) -> float:
    """The k-th fraction of the base-2 van der Corput sequence: k's binary digits mirrored after the point."""
    f, scale = 0.0, 1.0
    while k:
        scale /= 2
        f += (k & 1) * scale
        k >>= 1
    return f


def raster_for(scene: Scene) -> OcclusionRaster | None:
    """An occlusion raster for scenes big enough that it pays, or None.

    Its cells are clearance / sqrt(2) wide, so one is marked where its centre comes within half the clearance
    of an obstacle (coarser where that would be too many cells): finer cells catch a few more candidates but
    take longer to mark than the exact checks they save.
    """
    if len(scene.obstacles) < RASTER_MIN_OBSTACLES or scene.clearance <= 2 * MARGIN:  # no margin to mark
        return None
    x0, y0, x1, y1 = scene.bounds
    return OcclusionRaster(scene, max(scene.clearance / np.sqrt(2), np.sqrt((x1 - x0) * (y1 - y0) / RASTER_MAX_CELLS)))


__all__ = ["OcclusionRaster", "cone_candidates", "raster_for"]
