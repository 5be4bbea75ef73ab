"""Obstacle types: each carries every operation the layers above need, so a new kind is added here alone.

The geometry kernels see an obstacle as a convex polygon (its CCW boundary :meth:`Obstacle.edges`) and/or
discs (:meth:`Obstacle.discs`); the tangent graph asks for its clearance circles; the world for its Pymunk
shapes; pictures for its outline; the optimum cache for a key. Scene files name the type
(``"type": "polygon"``), looked up in :data:`OBSTACLE_TYPES`; :func:`register_obstacle_type` adds one.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar, Mapping

import numpy as np

TWO_PI = 2.0 * math.pi


class SceneError(ValueError):
    """A scene, or a point in it, breaks the rules; the message names the offending item."""


class Obstacle(ABC):
    """What every layer asks of an obstacle. Subclasses are frozen dataclasses with ``name`` and ``id``."""

    #: The ``"type"`` of this obstacle in a scene file.
    type_name: ClassVar[str]
    name: str
    id: int | str | None

    @property
    def label(self) -> str:
        return f"obstacle {self.id} ({self.name})" if self.id is not None else f"obstacle ({self.name})"

    @classmethod
    @abstractmethod
    def from_dict(cls, raw: Mapping[str, Any], name: str, oid: int | str, label: str) -> "Obstacle":
        """Parse and validate the scene-file entry ``raw``; raise :class:`SceneError` naming ``label``."""

    @abstractmethod
    def to_dict(self) -> dict:
        """The scene-file entry of this obstacle (``type`` included)."""

    @abstractmethod
    def bounding_box(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower corner (2,), upper corner (2,))."""

    def edges(self) -> tuple[np.ndarray, np.ndarray]:
        """Boundary segments (starts (k, 2), ends (k, 2)) of the obstacle's convex polygon part, CCW."""
        return np.zeros((0, 2)), np.zeros((0, 2))

    def discs(self) -> tuple[np.ndarray, np.ndarray]:
        """The obstacle's disc parts: (centres (j, 2), radii (j,))."""
        return np.zeros((0, 2)), np.zeros(0)

    @abstractmethod
    def clearance_circles(self, clearance: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Circles whose hull is the obstacle grown by ``clearance``: (centres, radii, cone start, cone width).

        The cone (angles about each centre) is where that circle is part of the grown boundary; a shortest
        path touches a circle only there.
        """

    @abstractmethod
    def outline(self, clearance: float = 0.0, n_arc: int = 16) -> np.ndarray:
        """A closed polyline (N, 2) around the obstacle grown by ``clearance``, for pictures."""

    @abstractmethod
    def pymunk_shapes(self, body) -> list:
        """Pymunk shapes of this obstacle attached to ``body`` (the world's static body)."""

    @abstractmethod
    def cache_key(self) -> tuple:
        """A value that changes whenever the obstacle's geometry does (the optimum cache keys on it)."""

    def nearest_point(self, p: np.ndarray) -> np.ndarray:
        """The point of the obstacle's boundary nearest to ``p``."""
        best, best_d = None, math.inf
        a, b = self.edges()
        if len(a):
            ab = b - a
            t = np.clip(np.sum((p - a) * ab, axis=1) / np.sum(ab * ab, axis=1), 0.0, 1.0)
            q = a + t[:, None] * ab
            d = np.hypot(*(q - p).T)
            k = int(np.argmin(d))
            best, best_d = q[k], d[k]
        for c, r in zip(*self.discs()):
            v = p - c
            q = c + r * v / max(math.hypot(*v), 1e-300)
            if math.hypot(*(q - p)) < best_d:
                best, best_d = q, math.hypot(*(q - p))
        return best


#: Obstacle classes by their scene-file ``type``.
OBSTACLE_TYPES: dict[str, type[Obstacle]] = {}


def register_obstacle_type(cls: type[Obstacle]) -> type[Obstacle]:
    """Make ``cls`` loadable from scene files as ``{"type": cls.type_name, ...}`` (usable as a decorator)."""
    OBSTACLE_TYPES[cls.type_name] = cls
    return cls


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """z of the cross product of 2-D vectors (numpy 2 deprecates np.cross for them)."""
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _arc_points(center: np.ndarray, radius: float, a0: float, a1: float, n: int) -> np.ndarray:
    angles = np.linspace(a0, a1, n)
    return center + radius * np.stack([np.cos(angles), np.sin(angles)], axis=1)


@register_obstacle_type
@dataclass(frozen=True)
class Polygon(Obstacle):
    """A convex polygon obstacle; ``vertices`` is an (n, 2) array in counter-clockwise order."""

    vertices: np.ndarray
    name: str = "polygon"
    id: int | str | None = None
    type_name: ClassVar[str] = "polygon"

    @classmethod
    def from_dict(cls, raw, name, oid, label):
        if "vertices" not in raw:
            raise SceneError(f"{label}: a polygon needs 'vertices'")
        return cls(_convex_ccw(raw["vertices"], label), name=name, id=oid)

    def to_dict(self) -> dict:
        return {"type": self.type_name, "id": self.id, "name": self.name, "vertices": self.vertices.tolist()}

    def bounding_box(self):
        return self.vertices.min(axis=0), self.vertices.max(axis=0)

    def edges(self):
        return self.vertices, np.roll(self.vertices, -1, axis=0)

    def _normals(self) -> np.ndarray:
        """Outward normal angle of each CCW edge (edge i runs from vertex i to i + 1)."""
        e = np.roll(self.vertices, -1, axis=0) - self.vertices
        return np.arctan2(-e[:, 0], e[:, 1])

    def clearance_circles(self, clearance):
        # The normals of the edges before and after a vertex bound the part of its circle on the grown
        # boundary; elsewhere that circle lies inside the margin.
        normal = self._normals()
        before = np.roll(normal, 1)
        n = len(self.vertices)
        return self.vertices.copy(), np.full(n, float(clearance)), before, np.mod(normal - before, TWO_PI)

    def outline(self, clearance=0.0, n_arc=16):
        if clearance <= 0:
            return np.vstack([self.vertices, self.vertices[:1]])
        normal = self._normals()
        parts = []
        for i, v in enumerate(self.vertices):
            a0 = normal[i - 1]
            parts.append(_arc_points(v, clearance, a0, a0 + np.mod(normal[i] - a0, TWO_PI), n_arc))
        return np.vstack(parts + [parts[0][:1]])

    def pymunk_shapes(self, body):
        import pymunk

        return [pymunk.Poly(body, [tuple(map(float, v)) for v in self.vertices])]

    def cache_key(self):
        return (self.type_name, tuple(map(tuple, np.round(self.vertices, 12).tolist())))


@register_obstacle_type
@dataclass(frozen=True)
class Circle(Obstacle):
    """A disc obstacle with ``center`` (2,) and ``radius``."""

    center: np.ndarray
    radius: float
    name: str = "circle"
    id: int | str | None = None
    type_name: ClassVar[str] = "circle"

    @classmethod
    def from_dict(cls, raw, name, oid, label):
        try:
            center = np.asarray(raw["center"], dtype=float)
            radius = float(raw["radius"])
        except (KeyError, TypeError, ValueError) as exc:
            raise SceneError(f"{label}: a circle needs 'center' [x, y] and a numeric 'radius' ({exc})") from None
        if center.shape != (2,) or not np.all(np.isfinite(center)):
            raise SceneError(f"{label}: 'center' must be [x, y]")
        if not math.isfinite(radius) or radius <= 0:
            raise SceneError(f"{label}: radius must be positive, got {radius:g}")
        return cls(center, radius, name=name, id=oid)

    def to_dict(self) -> dict:
        return {"type": self.type_name, "id": self.id, "name": self.name, "center": self.center.tolist(),
                "radius": self.radius}

    def bounding_box(self):
        return self.center - self.radius, self.center + self.radius

    def discs(self):
        return self.center[None].copy(), np.array([float(self.radius)])

    def clearance_circles(self, clearance):
        return self.center[None].copy(), np.array([self.radius + clearance]), np.zeros(1), np.full(1, TWO_PI)

    def outline(self, clearance=0.0, n_arc=16):
        return _arc_points(self.center, self.radius + clearance, 0.0, TWO_PI, 6 * n_arc)

    def pymunk_shapes(self, body):
        import pymunk

        return [pymunk.Circle(body, float(self.radius), tuple(map(float, self.center)))]

    def cache_key(self):
        return (self.type_name, tuple(np.round(self.center, 12).tolist()), round(float(self.radius), 12))


def _convex_ccw(vertices: Any, label: str) -> np.ndarray:
    """Validate a simple convex polygon, drop collinear vertices, return it counter-clockwise."""
    try:
        v = np.asarray(vertices, dtype=float)
    except (TypeError, ValueError):
        raise SceneError(f"{label}: vertices must be a list of [x, y] pairs of numbers") from None
    if v.ndim != 2 or v.shape[1] != 2:
        raise SceneError(f"{label}: vertices must be a list of [x, y] pairs")
    if len(v) < 3:
        raise SceneError(f"{label}: a polygon needs at least three vertices, got {len(v)}")
    if not np.all(np.isfinite(v)):
        raise SceneError(f"{label}: vertices must be finite numbers")
    edge = np.roll(v, -1, axis=0) - v
    turn = _cross(edge, np.roll(edge, -1, axis=0))
    scale = max(np.abs(v).max(), 1.0) ** 2
    keep = np.abs(np.roll(turn, 1)) > 1e-12 * scale  # vertex i is collinear if edges i-1, i do not turn
    v = v[keep]
    if len(v) < 3:
        raise SceneError(f"{label}: the vertices are collinear; a polygon needs area")
    edge = np.roll(v, -1, axis=0) - v
    turn = _cross(edge, np.roll(edge, -1, axis=0))
    if not (np.all(turn > 0) or np.all(turn < 0)):
        raise SceneError(f"{label}: polygon is not convex; split it into convex parts")
    if turn[0] < 0:
        v = v[::-1].copy()
        edge = np.roll(v, -1, axis=0) - v
    # A convex turn sequence can still wind twice (a star); total turning must be one revolution.
    heading = np.arctan2(edge[:, 1], edge[:, 0])
    total = np.sum(np.mod(np.diff(np.append(heading, heading[0])), TWO_PI))
    if abs(total - TWO_PI) > 1e-6:
        raise SceneError(f"{label}: polygon is self-intersecting")
    return v
