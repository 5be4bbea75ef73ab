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
        """Parse and validate the scene-file entry ``raw``; raise :class:`SceneError` naming ``label``.

        :func:`check_keys` refuses keys the type does not know, so a misspelt one is not ignored.
        """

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

    def __post_init__(self):
        # validated here, so a Polygon built in code obeys the same rules as one read from a file
        object.__setattr__(self, "vertices", _convex_ccw(self.vertices, self.label))

    @classmethod
    def from_dict(cls, raw, name, oid, label):
        check_keys(raw, ("vertices",), label)
        return cls(raw["vertices"], name=name, id=oid)

    @classmethod
    def convex(cls, vertices, name: str = "polygon", id: int | str | None = None) -> "Polygon":
        """A polygon whose vertices a generator made strictly convex and counter-clockwise: checked in one
        pass (finite, every turn a left turn, one revolution), the full validation of a file's polygon only
        where that check fails (which then names the problem)."""
        v = np.array(vertices, dtype=float)
        if v.ndim == 2 and v.shape[0] >= 3 and v.shape[1] == 2 and np.isfinite(v).all():
            e = np.concatenate([v[1:], v[:1]]) - v
            nxt = np.concatenate([e[1:], e[:1]])
            turns = e[:, 0] * nxt[:, 1] - e[:, 1] * nxt[:, 0]
            heading = np.arctan2(e[:, 1], e[:, 0])
            total = np.mod(np.concatenate([heading[1:], heading[:1]]) - heading, TWO_PI).sum()
            if (turns > 1e-9 * np.abs(v).max()).all() and abs(total - TWO_PI) <= 1e-6:
                poly = object.__new__(cls)
                for key, value in (("vertices", v), ("name", name), ("id", id)):
                    object.__setattr__(poly, key, value)
                return poly
        return cls(v, name=name, id=id)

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

    def __post_init__(self):
        center = real_array(self.center, f"{self.label}: 'center'")
        if center.shape != (2,) or not np.all(np.isfinite(center)):
            raise SceneError(f"{self.label}: 'center' must be [x, y] (two finite numbers), got {self.center!r}")
        radius = self.radius
        if (isinstance(radius, (bool, np.bool_)) or not isinstance(radius, (int, float, np.integer, np.floating))
                or not math.isfinite(radius) or radius <= 0):
            raise SceneError(f"{self.label}: radius must be positive (a finite number), got {radius!r}")
        object.__setattr__(self, "center", center)
        object.__setattr__(self, "radius", float(radius))

    @classmethod
    def from_dict(cls, raw, name, oid, label):
        check_keys(raw, ("center", "radius"), label)
        return cls(raw["center"], raw["radius"], name=name, id=oid)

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


def real_array(value: Any, what: str) -> np.ndarray:
    """``value`` (nested lists of numbers, or a numeric array) as a float array.

    numpy alone would turn ``"10"`` into 10.0 and ``True`` into 1.0; a scene file with those has a mistake
    in it, so text, bools and ``None`` are refused here, with ``what`` named.
    """
    def reals(v) -> bool:
        if isinstance(v, np.ndarray):
            return v.dtype.kind in "iuf"
        if isinstance(v, (list, tuple)):
            return all(reals(x) for x in v)
        return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_))

    if not reals(value):
        raise SceneError(f"{what} must be numbers, got {value!r}")
    try:
        return np.asarray(value, dtype=float)
    except ValueError:  # ragged nesting
        raise SceneError(f"{what} must be a regular list of numbers, got {value!r}") from None


#: Keys every scene-file obstacle entry may have, whatever its type.
COMMON_KEYS = ("id", "name", "type")


def check_keys(raw: Mapping[str, Any], keys: tuple[str, ...], label: str) -> None:
    """Refuse keys of the obstacle entry ``raw`` other than :data:`COMMON_KEYS` and ``keys`` (a misspelt key
    would otherwise be ignored and its default used)."""
    allowed = set(COMMON_KEYS) | set(keys)
    unknown = sorted(set(raw) - allowed, key=str)
    if unknown:
        raise SceneError(f"{label}: unknown keys {unknown}; a {raw.get('type')} takes {sorted(allowed)}")
    missing = [k for k in keys if k not in raw]
    if missing:
        raise SceneError(f"{label}: a {raw.get('type')} needs {missing}")


def _convex_ccw(vertices: Any, label: str) -> np.ndarray:
    """Validate a simple convex polygon and return it counter-clockwise, the same shape in the same place.

    Normalised: a closed ring (the first vertex repeated at the end, as GeoJSON and shapely write it),
    repeated consecutive vertices (within 1e-9 of the coordinates' scale) and vertices on a straight edge
    are dropped, since the polygon is the same without them. Refused, naming the vertex as given (from 0):
    a vertex that repeats a non-neighbouring one, a boundary that doubles back, a non-convex or
    self-intersecting outline, no area.
    """
    v = real_array(vertices, f"{label}: vertices")
    if v.ndim != 2 or v.shape[1] != 2:
        raise SceneError(f"{label}: vertices must be a list of [x, y] pairs")
    if not np.all(np.isfinite(v)):
        raise SceneError(f"{label}: vertices must be finite numbers")
    index = np.arange(len(v))  # each kept vertex's position in the input, for messages

    def at(k: int) -> str:
        return f"vertex {index[k]} ({v[k, 0]:g}, {v[k, 1]:g})"

    tol = 1e-9 * max(float(np.abs(v).max(initial=0.0)), 1.0)
    fresh = np.r_[True, np.hypot(*np.diff(v, axis=0).T) > tol] if len(v) else np.zeros(0, bool)
    v, index = v[fresh], index[fresh]
    if len(v) > 1 and math.hypot(*(v[-1] - v[0])) <= tol:  # a closed ring: its last vertex is its first
        v, index = v[:-1], index[:-1]
    if len(v) < 3:
        raise SceneError(f"{label}: a polygon needs at least three vertices (distinct), got {len(v)}")
    for k in range(len(v)):
        same = np.flatnonzero(np.hypot(*(v[k + 1:] - v[k]).T) <= tol)
        if same.size:
            raise SceneError(f"{label}: {at(k + 1 + int(same[0]))} repeats {at(k)}; a convex polygon visits "
                             f"each corner once")
    spread = np.linalg.svd(v - v.mean(axis=0), compute_uv=False)  # along and across the best line
    if spread[1] <= 1e-10 * spread[0]:
        raise SceneError(f"{label}: the vertices are collinear; a polygon needs area")
    e_in = v - np.roll(v, 1, axis=0)
    e_out = np.roll(v, -1, axis=0) - v
    norms = np.hypot(*e_in.T) * np.hypot(*e_out.T)
    sine, cosine = _cross(e_in, e_out) / norms, np.sum(e_in * e_out, axis=1) / norms
    straight = np.abs(sine) <= 1e-10
    back = np.flatnonzero(straight & (cosine < 0))
    if back.size:
        raise SceneError(f"{label}: the boundary doubles back at {at(int(back[0]))}; a polygon cannot have spikes")
    v, index, sine = v[~straight], index[~straight], sine[~straight]
    ccw = float(np.sum(_cross(v, np.roll(v, -1, axis=0)))) > 0  # the sign of the area
    wrong = np.flatnonzero(sine < 0 if ccw else sine > 0)
    if wrong.size:
        raise SceneError(f"{label}: polygon is not convex at {at(int(wrong[0]))}; split it into convex parts")
    if not ccw:
        v = v[::-1].copy()
    edge = np.roll(v, -1, axis=0) - v
    # A convex turn sequence can still wind twice (a star); total turning must be one revolution.
    heading = np.arctan2(edge[:, 1], edge[:, 0])
    total = np.sum(np.mod(np.diff(np.append(heading, heading[0])), TWO_PI))
    if abs(total - TWO_PI) > 1e-6:
        raise SceneError(f"{label}: polygon is self-intersecting")
    return v
