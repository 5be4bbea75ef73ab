"""The Pymunk world built from a scene: static shapes, clearance queries, swept collision checks and lidar.

Pymunk answers the broad questions (nearest obstacle, does this swept disc touch anything, ray casts); a
swept check that Pymunk flags is settled by the exact distances of :mod:`sweeper_env.geometry`, so a motion
that keeps exactly the clearance is legal, as the rules say.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
import pymunk

from sweeper_env import geometry, kernels
from sweeper_env.pieces import Arc, Line
from sweeper_env.scene import Scene

OBSTACLE = 0b01
WALL = 0b10
#: Motions are measured exactly up to the clearance plus this; beyond, only "clear" matters.
NEAR = 1.0
#: What :meth:`World.clearance` answers when no obstacle is within reach (an empty scene).
FAR = 1e4
_OBSTACLES = pymunk.ShapeFilter(mask=OBSTACLE)
_EVERYTHING = pymunk.ShapeFilter(mask=OBSTACLE | WALL)


class World:
    """Static Pymunk space of one scene (rebuilt by the environment at every reset)."""

    def __init__(self, scene: Scene, near: float = NEAR):
        self.scene = scene
        self.near = max(float(near), NEAR)  # motions are measured exactly up to the clearance + this
        self.space = pymunk.Space()
        body = self.space.static_body
        for index, o in enumerate(scene.obstacles):
            for shape in o.pymunk_shapes(body):
                shape.filter = pymunk.ShapeFilter(categories=OBSTACLE)
                shape.obstacle_index = index
                self.space.add(shape)
        x0, y0, x1, y1 = scene.bounds
        corners = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
        for a, b in zip(corners, corners[1:] + corners[:1]):
            wall = pymunk.Segment(body, a, b, 0.0)
            wall.filter = pymunk.ShapeFilter(categories=WALL)
            self.space.add(wall)
        self._read_edges()
        self.geometry = WorldGeometry(self.space, len(scene.obstacles), scene.bounds)

    def _read_edges(self) -> None:
        """Ray-cast data read back from the Pymunk shapes: segments (walls, polygon edges) and discs."""
        starts, ends, centers, radii, walls = [], [], [], [], []
        for shape in self.space.shapes:
            if isinstance(shape, pymunk.Poly):
                v = [tuple(p) for p in shape.get_vertices()]  # counter-clockwise, as Chipmunk keeps them
                starts += v
                ends += v[1:] + v[:1]
                walls += [False] * len(v)
            elif isinstance(shape, pymunk.Segment):
                starts.append(tuple(shape.a))
                ends.append(tuple(shape.b))
                walls.append(True)
            else:
                centers.append(tuple(shape.offset))
                radii.append(shape.radius)
        self._is_wall = np.array(walls, bool)
        self.seg_a = np.array(starts, float)
        self.seg_d = np.array(ends, float) - self.seg_a
        self._sax, self._say = self.seg_a[:, 0].copy(), self.seg_a[:, 1].copy()
        self._ssx, self._ssy = self.seg_d[:, 0].copy(), self.seg_d[:, 1].copy()
        ends_arr = self.seg_a + self.seg_d
        self._lo_x, self._hi_x = np.minimum(self.seg_a[:, 0], ends_arr[:, 0]), np.maximum(self.seg_a[:, 0], ends_arr[:, 0])
        self._lo_y, self._hi_y = np.minimum(self.seg_a[:, 1], ends_arr[:, 1]), np.maximum(self.seg_a[:, 1], ends_arr[:, 1])
        self.disc_c = np.array(centers, float).reshape(-1, 2)
        self.disc_r = np.array(radii, float)
        self._dcx, self._dcy = self.disc_c[:, 0].copy(), self.disc_c[:, 1].copy()
        # the same, packed for the compiled observation (sweeper_env.kernels.step.observe)
        self.lidar_arrays = (np.ascontiguousarray(np.vstack([self._sax, self._say, self._ssx, self._ssy, self._lo_x,
                                                             self._hi_x, self._lo_y, self._hi_y]).reshape(8, -1)),
                             self._is_wall.copy(), np.ascontiguousarray(np.vstack([self._dcx, self._dcy, self.disc_r]).reshape(3, -1)))

    # -- queries ----------------------------------------------------------------------------------------

    def clearance(self, x: float, y: float, max_distance: float = FAR) -> float:
        """Distance from (x, y) to the nearest obstacle (negative inside one); walls do not count."""
        hit = self.space.point_query_nearest((x, y), max_distance, _OBSTACLES)
        return hit.distance if hit is not None else max_distance

    def motion_clearance(self, piece: Line | Arc) -> float:
        """Smallest distance from a step's motion (a line or arc) to any obstacle: exact below the
        clearance + :attr:`near` (at least :data:`NEAR`), ``inf`` beyond (the exact value is not needed there).

        Cheap when nothing is near: Pymunk sweeps a disc of radius clearance + near + sagitta along the chords,
        which bounds the arc; only when that touches something is the exact distance computed, on the
        geometry read back from the Pymunk shapes (:attr:`geometry`), as the batched check does.
        """
        c = self.scene.clearance + self.near
        if isinstance(piece, Line):
            chords, sag = [((piece.start[0], piece.start[1]), (piece.end[0], piece.end[1]))], 0.0
        else:
            n = max(1, int(math.ceil(abs(piece.sweep) / (math.pi / 8))))
            cx, cy, r = piece.center[0], piece.center[1], piece.radius
            angles = [piece.start_angle + piece.sweep * k / n for k in range(n + 1)]
            pts = [(cx + r * math.cos(a), cy + r * math.sin(a)) for a in angles]
            chords = list(zip(pts[:-1], pts[1:]))
            sag = r * (1.0 - math.cos(abs(piece.sweep) / (2 * n)))
        if not any(self.space.segment_query(a, b, c + sag + 1e-6, _OBSTACLES) for a, b in chords):
            return math.inf
        if isinstance(piece, Line):
            d = float(geometry.min_clearance_segments(self.geometry, piece.start, piece.end, c)[0])
        else:
            d = float(geometry.min_clearance_arcs(self.geometry, piece.center, piece.radius, piece.start_angle, piece.sweep, c)[0])
        return d if d < c else math.inf

    def segment_clearances(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """:meth:`motion_clearance` of N straight motions a -> b (M, 2) at once: the same figures."""
        c = self.scene.clearance + self.near
        out = geometry.min_clearance_segments(self.geometry, a, b, c)
        out[out >= c] = math.inf
        return out

    def motion_clearances(self, start: np.ndarray, heading: np.ndarray, curvature: np.ndarray, length: np.ndarray) -> np.ndarray:
        """:meth:`motion_clearance` of N constant-curvature motions at once (inf where ``length`` is 0)."""
        c = self.scene.clearance + self.near
        out = np.full(len(length), np.inf)
        line = (curvature == 0.0) & (length > 0)
        arc = (curvature != 0.0) & (length > 0)
        if line.any():
            u = np.stack([np.cos(heading[line]), np.sin(heading[line])], axis=1)
            out[line] = self.segment_clearances(start[line], start[line] + length[line, None] * u)
        if arc.any():
            k, h, p = curvature[arc], heading[arc], start[arc]
            r = 1.0 / np.abs(k)
            d = np.where(k > 0, 1.0, -1.0)
            center = p + (d * r)[:, None] * np.stack([-np.sin(h), np.cos(h)], axis=1)
            out[arc] = geometry.min_clearance_arcs(self.geometry, center, r, h - d * math.pi / 2, d * length[arc] / r, c)
        out[out >= c] = np.inf
        return out

    def clearances(self, points: np.ndarray) -> np.ndarray:
        """:meth:`clearance` of N points at once (signed: negative inside an obstacle)."""
        return self.geometry.signed_clearance(points)

    def lidar(self, x: float, y: float, heading_rad: float, n_rays: int, max_range: float, fov_rad: float,
              outside: bool = False) -> np.ndarray:
        """Ranges (n_rays,) to the first obstacle or wall along each ray, all rays at once (the compiled
        kernel of :meth:`lidars` when numba is there, else numpy).

        ``outside=True`` promises (x, y) is outside every obstacle: a ray then enters a convex polygon
        through an edge that faces it first, so edges facing away are skipped (about half of them).
        """
        if kernels.AVAILABLE:
            return self.lidars(np.array([float(x)]), np.array([float(y)]), np.array([float(heading_rad)]), n_rays,
                               max_range, fov_rad, np.array([bool(outside)]))[0]
        angles = heading_rad + ray_offsets(n_rays, fov_rad)
        dx, dy = np.cos(angles)[:, None], np.sin(angles)[:, None]
        # rays p + t (dx, dy) against segments a + s d, by 2-D cross products; parallel pairs never hit
        # only segments whose box comes within range can be hit
        ax = self._sax - x
        ay = self._say - y
        near = (self._lo_x <= x + max_range) & (self._hi_x >= x - max_range)
        near &= (self._lo_y <= y + max_range) & (self._hi_y >= y - max_range)
        if outside:  # CCW obstacle edges face the robot where it lies on their right
            near &= self._is_wall | (self._ssx * ay - self._ssy * ax > 0)
        ssx, ssy, ax, ay = self._ssx[near], self._ssy[near], ax[near], ay[near]
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / (dx * ssy - dy * ssx)
            t = (ax * ssy - ay * ssx) * inv
            s = (ax * dy - ay * dx) * inv
        t[~((t >= 0) & (s >= 0) & (s <= 1))] = np.inf  # NaN (parallel) compares False: no hit
        best = np.minimum(t.min(axis=1, initial=np.inf), float(max_range))
        if len(self.disc_r):
            best = np.minimum(best, self._disc_hits(dx, dy, self.disc_c[:, 0] - x, self.disc_c[:, 1] - y))
        return best

    def _disc_hits(self, dx, dy, ox, oy) -> np.ndarray:
        """Distance along each ray (dx, dy) to the first disc it meets (inf if none), discs on the last axis
        with their centres at (ox, oy) from the ray's origin; the arrays broadcast against each other."""
        proj = dx * ox + dy * oy
        disc = proj * proj - (ox * ox + oy * oy - self.disc_r * self.disc_r)
        root = np.sqrt(np.maximum(disc, 0.0))
        near_t = np.where(proj - root >= 0, proj - root, proj + root)
        near_t[(disc < 0) | (near_t < 0)] = np.inf
        return near_t.min(axis=-1)

    def lidars(self, x: np.ndarray, y: np.ndarray, heading_rad: np.ndarray, n_rays: int, max_range: float,
               fov_rad: float, outside: np.ndarray) -> np.ndarray:
        """:meth:`lidar` of N robots at once: (N, n_rays). Only (robot, edge) pairs in range (and facing the
        robot, where it is outside every obstacle) are intersected, so the work follows the edges near each."""
        n = len(x)
        out = np.full((n, n_rays), float(max_range))
        if n == 0 or n_rays == 0:
            return out
        offsets = ray_offsets(n_rays, fov_rad)
        angles = heading_rad[:, None] + offsets[None]
        dx, dy = np.cos(angles), np.sin(angles)
        if kernels.AVAILABLE:
            kernels.lidar(np.ascontiguousarray(x, float), np.ascontiguousarray(y, float), dx, dy, float(max_range),
                          self._sax, self._say, self._ssx, self._ssy, self._lo_x, self._hi_x, self._lo_y, self._hi_y,
                          self._is_wall, np.ascontiguousarray(outside, bool), self._dcx, self._dcy, self.disc_r, out)
            return out
        ax = self._sax[None] - x[:, None]
        ay = self._say[None] - y[:, None]
        near = (self._lo_x[None] <= (x + max_range)[:, None]) & (self._hi_x[None] >= (x - max_range)[:, None])
        near &= (self._lo_y[None] <= (y + max_range)[:, None]) & (self._hi_y[None] >= (y - max_range)[:, None])
        near &= self._is_wall[None] | ~outside[:, None] | (self._ssx[None] * ay - self._ssy[None] * ax > 0)
        robot, edge = np.nonzero(near)
        if len(robot):
            ssx, ssy = self._ssx[edge][:, None], self._ssy[edge][:, None]
            pax, pay = ax[robot, edge][:, None], ay[robot, edge][:, None]
            rdx, rdy = dx[robot], dy[robot]
            with np.errstate(divide="ignore", invalid="ignore"):
                inv = 1.0 / (rdx * ssy - rdy * ssx)
                t = (pax * ssy - pay * ssx) * inv
                s = (pax * rdy - pay * rdx) * inv
            t[~((t >= 0) & (s >= 0) & (s <= 1))] = np.inf
            first = np.flatnonzero(np.r_[True, robot[1:] != robot[:-1]])
            out[robot[first]] = np.minimum(np.minimum.reduceat(t, first, axis=0), float(max_range))
        if len(self.disc_r):
            ox = self.disc_c[None, None, :, 0] - x[:, None, None]
            oy = self.disc_c[None, None, :, 1] - y[:, None, None]
            out = np.minimum(out, self._disc_hits(dx[..., None], dy[..., None], ox, oy))
        return out

    def lidar_pymunk(self, x: float, y: float, heading_rad: float, n_rays: int, max_range: float, fov_rad: float) -> np.ndarray:
        """The same ranges from Pymunk's one-ray-at-a-time queries (the reference :meth:`lidar` is tested on)."""
        out = np.full(n_rays, float(max_range))
        for k, a in enumerate(heading_rad + ray_offsets(n_rays, fov_rad)):
            end = (x + max_range * math.cos(a), y + max_range * math.sin(a))
            hit = self.space.segment_query_first((x, y), end, 0.0, _EVERYTHING)
            if hit is not None:
                out[k] = hit.alpha * max_range
        return out


@lru_cache(maxsize=32)
def ray_offsets(n_rays: int, fov_rad: float) -> np.ndarray:
    """Ray angles relative to the heading: evenly over the field of view (a full circle has no repeat)."""
    if fov_rad >= 2 * math.pi - 1e-9:
        return np.linspace(-math.pi, math.pi, n_rays, endpoint=False)
    return np.linspace(-fov_rad / 2, fov_rad / 2, n_rays)


class WorldGeometry:
    """The obstacles as read back from the Pymunk space, in the arrays the exact kernels of
    :mod:`sweeper_env.geometry` take (a stand-in for a Scene there): Pymunk stays the authority."""

    def __init__(self, space: pymunk.Space, n_obstacles: int, bounds: tuple[float, float, float, float]):
        self.obstacles = range(n_obstacles)  # the kernels need only how many there are
        self.bounds = bounds
        edges: dict[int, list] = {}
        discs = []
        for shape in space.shapes:
            index = getattr(shape, "obstacle_index", None)
            if index is None:
                continue  # a wall
            if isinstance(shape, pymunk.Poly):
                edges.setdefault(index, []).append(np.array([tuple(p) for p in shape.get_vertices()], float))
            elif isinstance(shape, pymunk.Circle):
                discs.append((index, tuple(shape.offset), shape.radius))
        starts, ends, owner = [], [], []
        for index in sorted(edges):
            for v in edges[index]:
                starts.append(v)
                ends.append(np.roll(v, -1, axis=0))
                owner.append(np.full(len(v), index))
        self.edges = ((np.concatenate(starts), np.concatenate(ends), np.concatenate(owner)) if starts
                      else (np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0, int)))
        self.disc_arrays = (np.array([c for _, c, _ in discs], float).reshape(-1, 2),
                            np.array([r for _, _, r in discs], float), np.array([i for i, _, _ in discs], int))
        lo = np.full((n_obstacles, 2), np.inf)
        hi = np.full((n_obstacles, 2), -np.inf)
        a, _, o = self.edges
        np.minimum.at(lo, o, a)
        np.maximum.at(hi, o, a)
        c, r, o = self.disc_arrays
        np.minimum.at(lo, o, c - r[:, None])
        np.maximum.at(hi, o, c + r[:, None])
        self.bounding_boxes = (lo, hi)
        a, b, owner = self.edges
        count = np.bincount(owner, minlength=n_obstacles)
        self._flat = (a[:, 0].copy(), a[:, 1].copy(), b[:, 0].copy(), b[:, 1].copy(), np.cumsum(count) - count, count,
                      c[:, 0].copy(), c[:, 1].copy(), r.copy())  # the compiled kernel's arguments
        # the same, packed for the compiled step (sweeper_env.kernels.step.drive): obstacle boxes (4, O),
        # per obstacle its first edge, edge count, first disc and disc count (4, O), edges (4, E), discs (3, D)
        dcount = np.bincount(o, minlength=n_obstacles)
        self.kernel_arrays = (np.ascontiguousarray(np.vstack([lo.T, hi.T])),
                              np.ascontiguousarray(np.vstack([np.cumsum(count) - count, count, np.cumsum(dcount) - dcount, dcount]).astype(np.int64)),
                              np.ascontiguousarray(np.vstack([a.T, b.T])), np.ascontiguousarray(np.vstack([c.T, r[None]])))

    def signed_clearance(self, points: np.ndarray) -> np.ndarray:
        """Distance (N,) from each point to the nearest obstacle, negative inside one (as Pymunk's)."""
        p = np.asarray(points, float).reshape(-1, 2)
        if kernels.AVAILABLE:
            out = np.empty(len(p))
            kernels.signed_clearance(p[:, 0].copy(), p[:, 1].copy(), *self._flat, FAR, out)
            return out
        best = np.full(len(p), FAR)
        a, b, owner = self.edges
        if len(owner):
            d = geometry.point_segment_distance(p[:, None], a[None], b[None])  # (N, E)
            side = geometry.cross(b - a, p[:, None] - a[None])  # > 0: inside the CCW edge's half-plane
            firsts = np.flatnonzero(np.r_[True, owner[1:] != owner[:-1]])
            dist = np.minimum.reduceat(d, firsts, axis=1)
            inside = np.minimum.reduceat(side, firsts, axis=1) > 0
            best = np.minimum(best, np.where(inside, -dist, dist).min(axis=1))
        c, r, _ = self.disc_arrays
        if len(r):
            best = np.minimum(best, (geometry.norm(p[:, None] - c[None]) - r[None]).min(axis=1))
        return best
