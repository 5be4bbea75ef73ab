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

from sweeper_env import geometry
from sweeper_env.pieces import Arc, Line
from sweeper_env.scene import Scene

OBSTACLE = 0b01
WALL = 0b10
_OBSTACLES = pymunk.ShapeFilter(mask=OBSTACLE)
_EVERYTHING = pymunk.ShapeFilter(mask=OBSTACLE | WALL)


class World:
    """Static Pymunk space of one scene (rebuilt by the environment at every reset)."""

    def __init__(self, scene: Scene):
        self.scene = scene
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

    # -- queries ----------------------------------------------------------------------------------------

    def clearance(self, x: float, y: float, max_distance: float = 1e4) -> float:
        """Distance from (x, y) to the nearest obstacle (negative inside one); walls do not count."""
        hit = self.space.point_query_nearest((x, y), max_distance, _OBSTACLES)
        return hit.distance if hit is not None else max_distance

    def motion_clearance(self, piece: Line | Arc) -> float:
        """Exact smallest distance from a step's motion (a line or arc) to any obstacle.

        Cheap when nothing is near: Pymunk sweeps a disc of radius clearance + sagitta along the chords,
        which bounds the arc; only when that touches something is the exact distance computed. Returns
        ``inf`` when the motion keeps more than the clearance (the exact value is not needed then).
        """
        c = self.scene.clearance
        if isinstance(piece, Line):
            chords, sag = [((piece.start[0], piece.start[1]), (piece.end[0], piece.end[1]))], 0.0
        else:
            n = max(1, int(math.ceil(abs(piece.sweep) / (math.pi / 8))))
            cx, cy, r = piece.center[0], piece.center[1], piece.radius
            angles = [piece.start_angle + piece.sweep * k / n for k in range(n + 1)]
            pts = [(cx + r * math.cos(a), cy + r * math.sin(a)) for a in angles]
            chords = list(zip(pts[:-1], pts[1:]))
            sag = r * (1.0 - math.cos(abs(piece.sweep) / (2 * n)))
        near = False
        for a, b in chords:
            if self.space.segment_query(a, b, c + sag + 1e-6, _OBSTACLES):
                near = True
                break
        if not near:
            return math.inf
        if isinstance(piece, Line):
            return float(geometry.min_clearance_segments(self.scene, piece.start, piece.end, c + 1.0)[0])
        return float(
            geometry.min_clearance_arcs(self.scene, piece.center, piece.radius, piece.start_angle, piece.sweep, c + 1.0)[0]
        )

    def lidar(self, x: float, y: float, heading_rad: float, n_rays: int, max_range: float, fov_rad: float,
              outside: bool = False) -> np.ndarray:
        """Ranges (n_rays,) to the first obstacle or wall along each ray, all rays at once (numpy).

        ``outside=True`` promises (x, y) is outside every obstacle: a ray then enters a convex polygon
        through an edge that faces it first, so edges facing away are skipped (about half of them).
        """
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
            ox = self.disc_c[:, 0] - x
            oy = self.disc_c[:, 1] - y
            proj = dx * ox + dy * oy
            disc = proj * proj - (ox * ox + oy * oy - self.disc_r * self.disc_r)
            root = np.sqrt(np.maximum(disc, 0.0))
            near_t = np.where(proj - root >= 0, proj - root, proj + root)
            near_t[(disc < 0) | (near_t < 0)] = np.inf
            best = np.minimum(best, near_t.min(axis=1))
        return best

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
