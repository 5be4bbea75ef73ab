"""Scene data model: convex polygons and circles inside a rectangle, with validation and loading.

Every number that defines the problem (bounds, clearance, top speed, minimum turning radius) lives here or
in :mod:`sweeper_env.robot`; the planner and the environment read them from a :class:`Scene`.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import cached_property, lru_cache
from importlib import resources
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from sweeper_env.scene.obstacles import OBSTACLE_TYPES, Obstacle, SceneError

#: The distance every path must keep from every obstacle in the CUMCM-2012 rules (exactly this is legal).
DEFAULT_CLEARANCE = 10.0
#: Straight-line top speed v0 in units per second.
DEFAULT_MAX_SPEED = 5.0
#: Smallest turning radius a path may use.
DEFAULT_MIN_TURN_RADIUS = 10.0


@dataclass(frozen=True, eq=False)
class Scene:
    """Obstacles inside the axis-aligned ``bounds`` (xmin, ymin, xmax, ymax).

    ``clearance`` is the distance a path keeps from every obstacle; walls need no margin.
    """

    obstacles: tuple[Obstacle, ...]
    bounds: tuple[float, float, float, float] = (0.0, 0.0, 800.0, 800.0)
    clearance: float = DEFAULT_CLEARANCE
    max_speed: float = DEFAULT_MAX_SPEED
    min_turn_radius: float = DEFAULT_MIN_TURN_RADIUS
    points: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    name: str = "scene"

    @cached_property
    def edges(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Every obstacle's polygon edges: (starts (E, 2), ends (E, 2), obstacle index (E,)), CCW per obstacle."""
        parts = [(*o.edges(), i) for i, o in enumerate(self.obstacles)]
        starts = [a for a, _, _ in parts if len(a)]
        if not starts:
            return np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0, dtype=int)
        ends = [b for a, b, _ in parts if len(a)]
        owner = [np.full(len(a), i) for a, _, i in parts if len(a)]
        return np.concatenate(starts), np.concatenate(ends), np.concatenate(owner)

    @cached_property
    def disc_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Every obstacle's discs: (centres (C, 2), radii (C,), obstacle index (C,))."""
        parts = [(*o.discs(), i) for i, o in enumerate(self.obstacles)]
        centers = np.concatenate([c for c, _, _ in parts] or [np.zeros((0, 2))]).reshape(-1, 2)
        radii = np.concatenate([r for _, r, _ in parts] or [np.zeros(0)]).astype(float)
        owner = np.concatenate([np.full(len(r), i) for _, r, i in parts] or [np.zeros(0)]).astype(int)
        return centers, radii, owner

    @cached_property
    def bounding_boxes(self) -> tuple[np.ndarray, np.ndarray]:
        """Every obstacle's bounding box: (lower corners (n, 2), upper corners (n, 2))."""
        boxes = [o.bounding_box() for o in self.obstacles]
        return (np.array([lo for lo, _ in boxes], float).reshape(-1, 2), np.array([hi for _, hi in boxes], float).reshape(-1, 2))

    def cache_key(self) -> tuple:
        """A value that changes whenever anything the planner reads does."""
        return (tuple(self.bounds), self.clearance, self.max_speed, self.min_turn_radius,
                tuple(o.cache_key() for o in self.obstacles))

    def obstacle_distances(self, points: np.ndarray) -> np.ndarray:
        """Exact Euclidean distance from each of ``points`` (N, 2) to each obstacle: (N, n_obstacles).

        Zero inside an obstacle.
        """
        from sweeper_env import geometry  # scene data stays importable without numpy-heavy helpers

        return geometry.points_to_obstacles(self, np.asarray(points, dtype=float).reshape(-1, 2))

    def clearance_at(self, points: np.ndarray) -> np.ndarray:
        """Distance from each point (N, 2) to the nearest obstacle (N,); 0 inside one."""
        from sweeper_env import geometry

        return geometry.point_clearances(self, np.asarray(points, float).reshape(-1, 2))

    def inside_bounds(self, points: np.ndarray, tol: float = 1e-9) -> np.ndarray:
        p = np.asarray(points, dtype=float).reshape(-1, 2)
        x0, y0, x1, y1 = self.bounds
        return (p[:, 0] >= x0 - tol) & (p[:, 0] <= x1 + tol) & (p[:, 1] >= y0 - tol) & (p[:, 1] <= y1 + tol)

    def check_point(self, point: Sequence[float], what: str = "point") -> np.ndarray:
        """Return ``point`` as an array, or raise :class:`SceneError` naming why it is not a legal position."""
        p = np.asarray(point, dtype=float)
        if p.shape != (2,) or not np.all(np.isfinite(p)):
            raise SceneError(f"{what} must be two finite numbers (x, y), got {point!r}")
        if not self.inside_bounds(p)[0]:
            raise SceneError(f"{what} ({p[0]:g}, {p[1]:g}) is outside the bounds {self.bounds}")
        d = self.obstacle_distances(p)[0]
        if d.size:
            k = int(np.argmin(d))
            if d[k] < self.clearance - 1e-9:
                raise SceneError(
                    f"{what} ({p[0]:g}, {p[1]:g}) is {d[k]:.3f} from {self.obstacles[k].label}; "
                    f"it must be at least the clearance {self.clearance:g}"
                )
        return p

    def point(self, name: str) -> np.ndarray:
        """A named point of the scene (``"O"``, ``"A"``, ...)."""
        try:
            return np.asarray(self.points[name], dtype=float)
        except KeyError:
            raise SceneError(f"unknown point {name!r}; this scene names {sorted(self.points)}") from None


def _parse_obstacle(raw: Mapping[str, Any], index: int) -> Obstacle:
    if not isinstance(raw, Mapping):
        raise SceneError(f"obstacle #{index}: expected an object, got {type(raw).__name__}")
    oid = raw.get("id", index + 1)
    kind = raw.get("type")
    name = str(raw.get("name", kind))
    label = f"obstacle {oid} ({name})"
    if kind not in OBSTACLE_TYPES:
        raise SceneError(f"{label}: unknown type {kind!r}; use one of {sorted(OBSTACLE_TYPES)}")
    return OBSTACLE_TYPES[kind].from_dict(raw, name, oid, label)


def _check_inside(obstacle: Obstacle, bounds: tuple[float, float, float, float]) -> None:
    x0, y0, x1, y1 = bounds
    lo, hi = obstacle.bounding_box()
    if lo[0] < x0 - 1e-9 or lo[1] < y0 - 1e-9 or hi[0] > x1 + 1e-9 or hi[1] > y1 + 1e-9:
        raise SceneError(f"{obstacle.label} reaches outside the bounds {bounds}")


def scene_from_dict(data: Mapping[str, Any]) -> Scene:
    """Build and validate a :class:`Scene` from the JSON layout of ``data/cumcm2012.json``."""
    if not isinstance(data, Mapping):
        raise SceneError("a scene must be a JSON object")
    unknown = set(data) - {"name", "description", "bounds", "clearance", "robot", "points", "obstacles"}
    if unknown:
        raise SceneError(f"unknown scene keys {sorted(unknown)}")
    try:
        bounds = tuple(float(b) for b in data.get("bounds", (0, 0, 800, 800)))
    except (TypeError, ValueError):
        raise SceneError("'bounds' must be [xmin, ymin, xmax, ymax]") from None
    if len(bounds) != 4 or not bounds[0] < bounds[2] or not bounds[1] < bounds[3]:
        raise SceneError(f"'bounds' must be [xmin, ymin, xmax, ymax] with min < max, got {bounds}")
    clearance = float(data.get("clearance", DEFAULT_CLEARANCE))
    if not clearance >= 0:
        raise SceneError(f"'clearance' must be non-negative, got {clearance}")
    robot = data.get("robot", {})
    max_speed = float(robot.get("max_speed", DEFAULT_MAX_SPEED))
    min_turn_radius = float(robot.get("min_turn_radius", DEFAULT_MIN_TURN_RADIUS))
    if not max_speed > 0 or not min_turn_radius > 0:
        raise SceneError("robot 'max_speed' and 'min_turn_radius' must be positive")
    raw_obstacles = data.get("obstacles", [])
    if not isinstance(raw_obstacles, list):
        raise SceneError("'obstacles' must be a list")
    obstacles = tuple(_parse_obstacle(raw, i) for i, raw in enumerate(raw_obstacles))
    for obstacle in obstacles:
        _check_inside(obstacle, bounds)
    scene = Scene(
        obstacles=obstacles,
        bounds=bounds,  # type: ignore[arg-type]
        clearance=clearance,
        max_speed=max_speed,
        min_turn_radius=min_turn_radius,
        points={},
        name=str(data.get("name", "scene")),
    )
    points = {}
    for key, value in dict(data.get("points", {})).items():
        points[str(key)] = tuple(scene.check_point(value, what=f"point {key}"))
    object.__setattr__(scene, "points", points)
    return scene


def load_scene(path: str | Path) -> Scene:
    """Load a scene file (JSON); errors name the file and the problem."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise SceneError(f"scene file {path} does not exist") from None
    except json.JSONDecodeError as exc:
        raise SceneError(f"scene file {path} is not valid JSON: {exc}") from None
    try:
        return scene_from_dict(data)
    except SceneError as exc:
        raise SceneError(f"scene file {path}: {exc}") from None


@lru_cache(maxsize=1)
def default_scene() -> Scene:
    """The CUMCM-2012 problem D scene shipped with the package."""
    text = resources.files("sweeper_env.scene").joinpath("data/cumcm2012.json").read_text()
    return scene_from_dict(json.loads(text))
