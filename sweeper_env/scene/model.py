"""Scene data model: convex polygons and circles inside a rectangle, with validation and loading.

Every number that defines the problem (bounds, clearance, top speed, minimum turning radius) lives here or
in :mod:`sweeper_env.robot`; the planner and the environment read them from a :class:`Scene`.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from functools import cached_property, lru_cache
from importlib import resources
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from sweeper_env.scene.obstacles import OBSTACLE_TYPES, Obstacle, SceneError, real_array

#: The distance every path must keep from every obstacle in the CUMCM-2012 rules (exactly this is legal).
DEFAULT_CLEARANCE = 10.0
#: Straight-line top speed v0 in units per second.
DEFAULT_MAX_SPEED = 5.0
#: Smallest turning radius a path may use.
DEFAULT_MIN_TURN_RADIUS = 10.0


#: The largest coordinate a scene may reach. The planner decides tangency and contact to within 1e-9 units;
#: a double holds that only for magnitudes up to about 1e6 (its spacing there is 1.2e-10), so a scene
#: beyond it is refused when it is built rather than answered wrongly ("no legal path") later.
MAX_COORDINATE = 1e6

#: Scene-file format versions this package reads; a file without "version" is version 1.
SUPPORTED_VERSIONS = (1, 2)
#: The first version that may declare moving obstacles (``"movers"``).
MOVERS_VERSION = 2
#: The keys of a scene file, and of its "robot" object.
SCENE_KEYS = ("version", "name", "description", "bounds", "clearance", "robot", "points", "obstacles", "movers")
ROBOT_KEYS = ("max_speed", "min_turn_radius")


def _positive(value: Any, what: str) -> float:
    """``value`` as a float if it is a finite real number above 0."""
    ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))
    if not ok or not math.isfinite(value) or value <= 0:
        raise SceneError(f"{what} must be a finite number > 0, got {value!r}")
    return float(value)


@dataclass(frozen=True, eq=False)
class Scene:
    """Obstacles inside the axis-aligned ``bounds`` (xmin, ymin, xmax, ymax).

    ``clearance`` is the distance a path keeps from every obstacle; walls need no margin. Everything is
    validated on construction (bounds, limits, obstacles inside the bounds with distinct ids, named points
    legal), so a Scene built in code obeys the rules a scene file does.
    """

    obstacles: tuple[Obstacle, ...]
    bounds: tuple[float, float, float, float] = (0.0, 0.0, 800.0, 800.0)
    clearance: float = DEFAULT_CLEARANCE
    max_speed: float = DEFAULT_MAX_SPEED
    min_turn_radius: float = DEFAULT_MIN_TURN_RADIUS
    points: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    name: str = "scene"
    #: moving obstacles (:class:`~sweeper_env.scene.movers.Mover`), the env's default ``movers``; the planner
    #: reads none of them (its yardstick is the static optimum)
    movers: tuple = ()

    def __post_init__(self):
        try:
            b = real_array(self.bounds, "'bounds'")
        except SceneError:
            b = np.zeros(0)
        bounds = tuple(b.tolist()) if b.shape == (4,) else ()
        if len(bounds) != 4 or not all(map(math.isfinite, bounds)) or not (bounds[0] < bounds[2] and bounds[1] < bounds[3]):
            raise SceneError(f"'bounds' must be [xmin, ymin, xmax, ymax], finite with min < max, got {self.bounds!r}")
        if max(map(abs, bounds)) > MAX_COORDINATE:
            raise SceneError(f"'bounds' {list(bounds)} reach {max(map(abs, bounds)):g}, beyond {MAX_COORDINATE:g}: the "
                             f"planner's tolerances (1e-9) need coordinates within +-{MAX_COORDINATE:g}; move the scene "
                             f"near the origin or scale it down")
        object.__setattr__(self, "bounds", bounds)
        # Inside an obstacle the distance to it is 0, so with clearance 0 every path through one would pass.
        object.__setattr__(self, "clearance", _positive(self.clearance, "'clearance'"))
        object.__setattr__(self, "max_speed", _positive(self.max_speed, "robot 'max_speed'"))
        object.__setattr__(self, "min_turn_radius", _positive(self.min_turn_radius, "robot 'min_turn_radius'"))
        if not isinstance(self.name, str):
            raise SceneError(f"the scene's 'name' must be text, got {self.name!r}")
        object.__setattr__(self, "obstacles", tuple(self.obstacles))
        seen: dict = {}
        for k, obstacle in enumerate(self.obstacles):
            if not isinstance(obstacle, Obstacle):
                raise SceneError(f"obstacle #{k}: expected an Obstacle, got {type(obstacle).__name__}")
            _check_inside(obstacle, bounds)
            if obstacle.id is not None and obstacle.id in seen:
                raise SceneError(f"obstacles #{seen[obstacle.id]} and #{k} share the id {obstacle.id!r}; "
                                 f"errors name obstacles by id, so ids must differ")
            seen.setdefault(obstacle.id, k)
        if not isinstance(self.points, Mapping):
            raise SceneError(f"'points' must map names to [x, y], got {type(self.points).__name__}")
        if self.movers:
            from sweeper_env.scene.movers import check_movers

            object.__setattr__(self, "movers", check_movers(self.movers, bounds))
        else:
            object.__setattr__(self, "movers", ())
        object.__setattr__(self, "points", {str(key): tuple(self.check_point(value, what=f"point {key}").tolist())
                                            for key, value in self.points.items()})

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
        key = self.__dict__.get("_cache_key")
        if key is None:  # the scene is frozen: computed once
            key = (tuple(self.bounds), self.clearance, self.max_speed, self.min_turn_radius,
                   tuple(o.cache_key() for o in self.obstacles))
            self.__dict__["_cache_key"] = key
        return key

    def _content(self) -> tuple:
        return (self.cache_key(), tuple(sorted(self.points.items())), self.name,
                tuple(m.cache_key() for m in self.movers))

    # Scenes are values: two built alike (a file loaded twice, a scene with a margin added twice) are equal and
    # hash alike, so every cache keyed by a scene (planners, optima, potentials) finds the other's answers.
    def __eq__(self, other) -> bool:
        return self is other or (isinstance(other, Scene) and self._content() == other._content())

    def __hash__(self) -> int:
        h = self.__dict__.get("_hash")
        if h is None:
            h = hash(self._content())
            self.__dict__["_hash"] = h
        return h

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
        try:
            p = real_array(point, what)
        except SceneError:
            p = np.zeros(0)  # text, bools or None: reported below like any other malformed point
        if p.shape != (2,) or not np.all(np.isfinite(p)):
            raise SceneError(f"{what} must be two finite numbers (x, y), got {point!r}")
        if not self.inside_bounds(p)[0]:
            raise SceneError(f"{what} ({p[0]:g}, {p[1]:g}) is outside the bounds {self.bounds}")
        if self.obstacles and self.clearance_at(p)[0] < self.clearance - 1e-9:  # the compiled query; then the names
            d = self.obstacle_distances(p)[0]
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
    if isinstance(oid, bool) or not isinstance(oid, (int, str)):
        raise SceneError(f"obstacle #{index}: 'id' must be a whole number or text, got {oid!r}")
    kind = raw.get("type")
    name = raw.get("name", kind)
    label = f"obstacle {oid} ({name})"
    if not isinstance(name, str):
        raise SceneError(f"{label}: 'name' must be text, got {name!r}")
    if kind not in OBSTACLE_TYPES:
        raise SceneError(f"{label}: unknown type {kind!r}; use one of {sorted(OBSTACLE_TYPES)}")
    return OBSTACLE_TYPES[kind].from_dict(raw, name, oid, label)


def _check_inside(obstacle: Obstacle, bounds: tuple[float, float, float, float]) -> None:
    x0, y0, x1, y1 = bounds
    lo, hi = obstacle.bounding_box()
    if lo[0] < x0 - 1e-9 or lo[1] < y0 - 1e-9 or hi[0] > x1 + 1e-9 or hi[1] > y1 + 1e-9:
        raise SceneError(f"{obstacle.label} reaches outside the bounds {bounds}")


def _refuse_unknown(data: Mapping[str, Any], known: tuple[str, ...], what: str) -> None:
    unknown = sorted(set(data) - set(known), key=str)
    if unknown:
        raise SceneError(f"unknown {what} keys {unknown}; {what} keys are {list(known)}")


def scene_from_dict(data: Mapping[str, Any]) -> Scene:
    """Build and validate a :class:`Scene` from the JSON layout of ``data/cumcm2012.json``.

    The layout is a schema: keys it does not define are refused (a misspelt key would otherwise leave
    its default in place), and ``version`` (default 1) must be one of :data:`SUPPORTED_VERSIONS`.
    """
    if not isinstance(data, Mapping):
        raise SceneError(f"a scene must be a JSON object, got {type(data).__name__}")
    _refuse_unknown(data, SCENE_KEYS, "scene")
    version = data.get("version", 1)
    if isinstance(version, bool) or version not in SUPPORTED_VERSIONS:
        raise SceneError(f"scene 'version' {version!r} is not supported; this sweeper-env reads versions "
                         f"{list(SUPPORTED_VERSIONS)}")
    if not isinstance(data.get("description", ""), str):
        raise SceneError("the scene's 'description' must be text")
    robot = data.get("robot", {})
    if not isinstance(robot, Mapping):
        raise SceneError(f"'robot' must be an object with {list(ROBOT_KEYS)}, got {robot!r}")
    _refuse_unknown(robot, ROBOT_KEYS, "robot")
    movers = data.get("movers", [])
    if "movers" in data and version < MOVERS_VERSION:
        raise SceneError(f"'movers' needs scene version {MOVERS_VERSION} or later (this file says version {version})")
    if not isinstance(movers, list):
        raise SceneError("'movers' must be a list of mover specs")
    raw_obstacles = data.get("obstacles", [])
    if not isinstance(raw_obstacles, list):
        raise SceneError("'obstacles' must be a list")
    return Scene(
        obstacles=tuple(_parse_obstacle(raw, i) for i, raw in enumerate(raw_obstacles)),
        bounds=data.get("bounds", (0, 0, 800, 800)),
        clearance=data.get("clearance", DEFAULT_CLEARANCE),
        max_speed=robot.get("max_speed", DEFAULT_MAX_SPEED),
        min_turn_radius=robot.get("min_turn_radius", DEFAULT_MIN_TURN_RADIUS),
        points=data.get("points", {}),
        name=data.get("name", "scene"),
        movers=tuple(movers),
    )


def _unique_keys(pairs: list[tuple[str, Any]]) -> dict:
    """A JSON object's pairs as a dict, refusing a key given twice (json keeps the last one silently)."""
    out: dict = {}
    for key, value in pairs:
        if key in out:
            raise SceneError(f"key {key!r} appears twice in one object")
        out[key] = value
    return out


def load_scene(path: str | Path) -> Scene:
    """Load a scene file (JSON); errors name the file and the problem."""
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"), object_pairs_hook=_unique_keys)
    except FileNotFoundError:
        raise SceneError(f"scene file {path} does not exist") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SceneError(f"scene file {path} cannot be read as text: {exc}") from None
    except json.JSONDecodeError as exc:
        raise SceneError(f"scene file {path} is not valid JSON: {exc}") from None
    except SceneError as exc:
        raise SceneError(f"scene file {path}: {exc}") from None
    try:
        return scene_from_dict(data)
    except SceneError as exc:
        raise SceneError(f"scene file {path}: {exc}") from None


def scene_to_dict(scene: Scene) -> dict:
    """The scene-file layout of ``scene`` (what :func:`scene_from_dict` reads back equal)."""
    if not isinstance(scene, Scene):
        raise SceneError(f"scene_to_dict: expected a Scene, got {type(scene).__name__}")
    obstacles = []
    for k, o in enumerate(scene.obstacles):
        entry = o.to_dict()
        if entry.get("id") is None:
            entry["id"] = k + 1  # what a file without ids gives the obstacle on reading
        obstacles.append(entry)
    out = {"version": MOVERS_VERSION if scene.movers else 1, "name": scene.name, "bounds": list(scene.bounds),
           "clearance": scene.clearance,
           "robot": {"max_speed": scene.max_speed, "min_turn_radius": scene.min_turn_radius},
           "points": {name: list(p) for name, p in scene.points.items()}, "obstacles": obstacles}
    if scene.movers:
        out["movers"] = [m.to_dict() for m in scene.movers]
    return out


def save_scene(scene: Scene, path: str | Path) -> Path:
    """Write ``scene`` as a scene file (JSON) at ``path``; :func:`load_scene` reads it back equal."""
    path = Path(path)
    text = json.dumps(scene_to_dict(scene), indent=1)
    try:
        path.write_text(text + "\n", encoding="utf-8")
    except OSError as exc:
        raise SceneError(f"cannot write the scene file {path}: {exc}") from None
    return path


@lru_cache(maxsize=1)
def default_scene() -> Scene:
    """The CUMCM-2012 problem D scene shipped with the package."""
    text = resources.files("sweeper_env.scene").joinpath("data/cumcm2012.json").read_text()
    return scene_from_dict(json.loads(text))
