"""The planner's front door: one object per scene answering shortest, tour, fastest and distance-to-go."""

from __future__ import annotations

import contextlib

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Sequence

import numpy as np

from sweeper_env.planner.fastest import fastest_path, optimise_route, turns_from_path
from sweeper_env.planner.field import GoalDistances
from sweeper_env.planner.potential import Departures, GoalPotential, TourPotential, node_distances_to, reaches_from
from sweeper_env.planner.graph import TangentGraph, point_terminal, pose_terminal
from sweeper_env.planner.path import Path, concatenate
from sweeper_env.planner.tour import smooth_tour
from sweeper_env.scene import Scene, SceneError, default_scene


class PlanningError(ValueError):
    """No legal path exists between the given points."""


@dataclass(frozen=True)
class Plan:
    """A planned path with the figures a results table prints."""

    task: str
    kind: str  # "shortest" | "fastest" | "cornered"
    path: Path
    max_speed: float

    @property
    def length(self) -> float:
        return self.path.length

    @property
    def time(self) -> float:
        return self.path.duration(self.max_speed)

    def to_dict(self) -> dict:
        return {"task": self.task, "kind": self.kind, "length": self.length, "time": self.time,
                "pieces": self.path.to_dicts()}


class Planner:
    """Exact planner for one scene. Building it costs tens of milliseconds; keep one per scene."""

    def __init__(self, scene: Scene | None = None):
        if scene is not None and not isinstance(scene, Scene):
            raise TypeError(f"Planner(scene): expected a Scene (see load_scene) or None, got {type(scene).__name__}")
        self.scene = scene or default_scene()
        if self.scene.clearance < self.scene.min_turn_radius:
            # a shortest path rounds an obstacle's corner on the circle of the clearance's radius
            raise SceneError(f"the planner needs clearance >= min_turn_radius: this scene's clearance "
                             f"{self.scene.clearance:g} would round corners tighter than its min_turn_radius "
                             f"{self.scene.min_turn_radius:g}")
        self.graph = TangentGraph(self.scene)
        self._departures: dict[float, Departures] = {}

    def _point(self, p, what: str) -> np.ndarray:
        return self.scene.check_point(p, what=what)

    def _waypoints(self, points: Sequence, what: str = "a tour") -> list[np.ndarray]:
        """Legal waypoints, at least two and no two in a row the same (a leg needs somewhere to go)."""
        if isinstance(points, (str, bytes)) or not isinstance(points, (Sequence, np.ndarray)):
            raise ValueError(f"{what} takes a sequence of (x, y) waypoints, got {type(points).__name__}")
        pts = [self._point(p, f"waypoint {i}") for i, p in enumerate(points)]
        if len(pts) < 2:
            raise ValueError(f"{what} needs at least two waypoints (a start and a goal), got {len(pts)}")
        for i, (a, b) in enumerate(zip(pts, pts[1:])):
            if np.hypot(*(b - a)) < 1e-9:
                raise ValueError(f"waypoints {i} and {i + 1} coincide at ({a[0]:g}, {a[1]:g}); drop one")
        return pts

    def _ends(self, start, goal, heading_rad) -> tuple[np.ndarray, np.ndarray, float | None]:
        """(start, goal, heading) of a query, checked in this order: legal points (a SceneError), a heading or
        None, and a PlanningError where start and goal coincide."""
        s, g = self._point(start, "start"), self._point(goal, "goal")
        heading_rad = _heading(heading_rad)
        if np.hypot(*(g - s)) < 1e-9:
            raise PlanningError(f"start and goal coincide at {tuple(s)}; there is no path to plan")
        return s, g, heading_rad

    def _terminals(self, s: np.ndarray, g: np.ndarray, heading_rad: float | None) -> tuple[list, list]:
        first = point_terminal(s) if heading_rad is None else pose_terminal(s, heading_rad, self.scene.min_turn_radius)
        return first, point_terminal(g)

    def shortest(self, start, goal, heading_rad: float | None = None) -> Path:
        """Shortest legal path from ``start`` to ``goal``; tangent to ``heading_rad`` at the start if given."""
        s, g, heading_rad = self._ends(start, goal, heading_rad)
        length, path = self.graph.shortest(*self._terminals(s, g, heading_rad))
        if path is None:
            raise PlanningError(self._no_path(s, g, heading_rad))
        return path

    def reachable(self, start, goal, heading_rad: float | None = None, departures: Departures | None = None) -> bool:
        """Whether :meth:`shortest` finds a path (it raises PlanningError exactly where this is False), without
        building the path. With a start heading and ``departures`` (this planner's, :meth:`departures`), the
        goal's node distances first look for a path the query is sure to hold (:func:`reaches_from`: a fifth
        of the query's time); the query decides where they find none."""
        try:
            s, g, heading_rad = self._ends(start, goal, heading_rad)
        except PlanningError:
            return False
        first, last = self._terminals(s, g, heading_rad)
        if departures is not None and heading_rad is not None:
            if departures.graph is not self.graph:
                raise ValueError("reachable: departures of another scene's planner")
            if reaches_from(departures, node_distances_to(departures, g), first):
                return True
        return bool(np.isfinite(self.graph.shortest_many([first], [last])[0][0, 0]))

    def _no_path(self, s, g, heading_rad) -> str:
        where = f"from ({s[0]:g}, {s[1]:g}) to ({g[0]:g}, {g[1]:g})"
        if heading_rad is not None:
            free = self.graph.shortest(point_terminal(s), point_terminal(g))[1]
            if free is not None:
                return (f"no legal path {where} leaves heading {heading_rad:g} rad: both turning circles of "
                        f"radius {self.scene.min_turn_radius:g} there cut an obstacle's margin or a wall")
        return f"no legal path {where}: the goal is cut off by obstacles' margins"

    def tour(self, points: Sequence, heading_rad: float | None = None) -> Path:
        """Shortest smooth path through ``points`` in order (tangent-continuous at every waypoint)."""
        pts = self._waypoints(points)
        length, path, _ = smooth_tour(self.graph, pts, _heading(heading_rad))
        if path is None:
            raise PlanningError("no legal smooth tour through the waypoints")
        return path

    def cornered_tour(self, points: Sequence) -> Path:
        """Shortest legs joined with corners at the waypoints: a lower bound for any smooth tour."""
        pts = self._waypoints(points, "a cornered tour")
        return concatenate([self.shortest(a, b) for a, b in zip(pts, pts[1:])])

    def fastest(self, start, goal, heading_rad: float | None = None, arcs_per_turn: int = 3) -> Path:
        """Minimum-time legal path: turning radius traded for speed under the rollover law, over routes.

        Every turn becomes a chain of ``arcs_per_turn`` tangent arcs (1 for single arcs). Routes other than
        the shortest are tried while they could still be faster.
        """
        s, g, heading_rad = self._ends(start, goal, heading_rad)
        arcs_per_turn = _arcs(arcs_per_turn)
        with one_blas_thread():
            path = fastest_path(self.graph, s, g, heading_rad, arcs_per_turn)
        if path is None:
            raise PlanningError(self._no_path(s, g, heading_rad))
        return path

    def fastest_tour(self, points: Sequence, heading_rad: float | None = None, arcs_per_turn: int = 3) -> Path:
        """Minimum-time smooth tour through ``points`` in order, along the smooth tour's route."""
        heading_rad, arcs_per_turn = _heading(heading_rad), _arcs(arcs_per_turn)
        tour = self.tour(points, heading_rad)
        pts = self._waypoints(points)
        turns = turns_from_path(tour, self.graph, heading_rad, waypoints=pts[1:-1])
        with one_blas_thread():
            path = optimise_route(self.scene, pts[0], pts[-1], turns, heading_rad, arcs_per_turn, waypoints=pts[1:-1])
        if path is None or path.duration(self.scene.max_speed) >= tour.duration(self.scene.max_speed):
            return tour
        return path.merged()

    def goal_distances(self, goal) -> GoalDistances:
        """Exact, vectorised distance-to-go to ``goal`` (heading free)."""
        return GoalDistances(self.graph, self._point(goal, "goal"))

    def departures(self, spacing: float = 8.0, all_pairs: bool = True) -> Departures:
        """The scene's grid of tangent departures behind every potential of that spacing (shared, lazy);
        ``all_pairs=False`` for a scene that serves few goals (see :class:`NodeDistances`)."""
        spacing = _positive("spacing", spacing)
        key = (spacing, bool(all_pairs))
        if key not in self._departures:
            self._departures[key] = Departures(self.graph, spacing, all_pairs=bool(all_pairs))
        return self._departures[key]

    def distance_field(self, goal, spacing: float = 8.0) -> GoalPotential:
        """Distance-to-go to ``goal`` exact on a grid of ``spacing`` and bilinear between: ``.at(x, y)``
        costs a few microseconds once its cell is known, ``field(points)`` is vectorised."""
        return GoalPotential(self.departures(spacing), self._point(goal, "goal"))

    def tour_distance(self, points: Sequence, spacing: float = 8.0) -> TourPotential:
        """Distance-to-go for a tour: ``.at(x, y, stage)`` to the next waypoint plus the remaining legs."""
        pts = self._waypoints(points, "a tour's distance-to-go")
        later = [self.shortest(a, b).length for a, b in zip(pts[1:], pts[2:])]
        return TourPotential(self.departures(spacing), pts, later)


#: The BLAS libraries' thread controller (threadpoolctl), made at the first optimisation; False without it.
_blas = None


def one_blas_thread():
    """A context in which BLAS and LAPACK run on one thread: the optimiser's matrices are a few dozen wide,
    and the threads OpenBLAS starts for them spin while they wait, which made an optimisation 10x slower
    on a machine that is busy (training, say) than on a quiet one."""
    global _blas
    if _blas is None:
        try:
            import scipy.optimize  # noqa: F401  (loads scipy's own BLAS first, so the controller sees it)
            from threadpoolctl import ThreadpoolController

            _blas = ThreadpoolController()
        except ImportError:
            _blas = False
    return _blas.limit(limits=1, user_api="blas") if _blas else contextlib.nullcontext()


def _real(value) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


def _heading(heading_rad) -> float | None:
    """None (heading free) or a finite angle, brought into [-pi, pi] (the same heading; far-off multiples of
    2 pi would otherwise reach the geometry unreduced)."""
    if heading_rad is None:
        return None
    if not _real(heading_rad) or not math.isfinite(heading_rad):
        raise ValueError(f"heading_rad must be None or a finite angle in radians, got {heading_rad!r}")
    return math.remainder(float(heading_rad), 2 * math.pi)


def _arcs(arcs_per_turn) -> int:
    if isinstance(arcs_per_turn, (bool, np.bool_)) or not isinstance(arcs_per_turn, (int, np.integer)) or arcs_per_turn < 1:
        raise ValueError(f"arcs_per_turn must be a whole number >= 1, got {arcs_per_turn!r}")
    return int(arcs_per_turn)


def _positive(name: str, value) -> float:
    if not _real(value) or not math.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return float(value)


@lru_cache(maxsize=8)
def planner_for(scene: Scene) -> Planner:
    """A shared planner per scene (scenes are values: equal scenes share one)."""
    return Planner(scene)


__all__ = ["Plan", "Planner", "PlanningError", "planner_for"]
