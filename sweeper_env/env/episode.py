"""What an episode is: the values reset decides once (:class:`Episode`), the robot's state as it drives
(:class:`RobotState`), and one step's motion (:class:`Motion`), which every phase of ``step`` reads."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np

from sweeper_env.env import optimum
from sweeper_env.pieces import Piece
from sweeper_env.planner import PlanningError
from sweeper_env.planner.path import Path
from sweeper_env.scene import Scene


@dataclass(frozen=True, eq=False)
class Episode:
    """Everything reset fixed for one episode.

    ``points`` is the start followed by the targets in order. ``heading_source`` says where the start
    heading came from: ``"optimum"`` (the fastest path's own first heading, so the heading-free optimum is
    the yardstick), ``"random"`` or ``"given"`` (the optimum starts with that heading).
    """

    scene: Scene
    points: tuple[np.ndarray, ...]
    heading: float
    heading_source: str
    time_limit: float
    penalty: float
    distance_to_go: object  # .at(x, y, stage) -> float: the shaping potential (shortest distance-to-go)
    start_distance: float  # the potential at the start: the shortest heading-free distance to go
    movers: tuple = ()  # the episode's moving obstacles (sweeper_env.scene.movers.Mover)
    _lazy: dict = field(default_factory=dict, repr=False)

    @property
    def start(self) -> np.ndarray:
        return self.points[0]

    @property
    def targets(self) -> tuple[np.ndarray, ...]:
        return self.points[1:]

    @property
    def goal(self) -> np.ndarray:
        return self.points[-1]

    @property
    def optimum_heading(self) -> float | None:
        """The heading the yardstick starts with: None (free) when the heading came from the optimum."""
        return None if self.heading_source == "optimum" else self.heading

    @property
    def optimum(self) -> dict:
        """The fastest path for this episode: {"time", "length", "start_heading", "pieces"}, computed on
        first use (only a successful episode needs it)."""
        if "optimum" not in self._lazy:
            prefetch = self._lazy.pop("prefetch", None)
            payload = prefetch.result() if prefetch is not None else None  # the worker's, if it has it
            if payload is None:
                payload = optimum.fastest(self.scene, list(self.points), self.optimum_heading)
            else:  # kept, so that the next episode of the same query asks the worker nothing
                optimum.remember("fastest", self.scene, *optimum.rounded(self.points, self.optimum_heading), payload)
            self._lazy["optimum"] = payload
        return self._lazy["optimum"]

    def prefetch(self, fastest: bool = True) -> None:
        """Ask the yardstick worker (:mod:`sweeper_env.env.yardstick`) for this episode's shortest path and, with
        ``fastest``, its optimum now, unless this process has them already: by the episode's end they are
        ready, or nearly (the shortest first: it takes a few milliseconds)."""
        from sweeper_env.env.yardstick import Prefetch

        def ask(slot: str, answer: str, kind: str, heading: float | None, known) -> None:
            pts, h = optimum.rounded(self.points, heading)
            if answer not in self._lazy and slot not in self._lazy and not known(self.scene, pts, h):
                self._lazy[slot] = Prefetch(self.scene, pts, h, kind)

        ask("prefetch_shortest", "shortest", "shortest", self.heading, optimum.shortest_known)  # leaves with the heading
        if fastest:
            ask("prefetch", "optimum", "fastest", self.optimum_heading, optimum.fastest_known)

    def withdraw(self) -> None:
        """The episode failed: its yardsticks are not needed (the worker drops the requests)."""
        for slot in ("prefetch_shortest", "prefetch"):
            prefetch = self._lazy.pop(slot, None)
            if prefetch is not None:
                prefetch.withdraw()

    def baseline_plan(self, dt: float):
        """The baseline planner's plan among this episode's movers (:mod:`sweeper_env.planner.moving`), from the
        start pose, arriving by the time limit; None where no route admits a speed profile. Computed once."""
        if "baseline" not in self._lazy:
            from sweeper_env.planner.moving import baseline

            try:
                plan = baseline(self.scene, list(self.points), self.heading, self.movers, dt, deadline=self.time_limit)
            except PlanningError:
                plan = None
            self._lazy["baseline"] = plan
        return self._lazy["baseline"]

    def baseline(self, config) -> float:
        """The baseline plan's time (NaN where there is none)."""
        plan = self.baseline_plan(config.dt)
        return plan.time if plan is not None else math.nan

    @property
    def shortest(self) -> Path:
        """The shortest path (or smooth tour) from the start pose, computed on first use."""
        if "shortest" not in self._lazy:
            prefetch = self._lazy.pop("prefetch_shortest", None)
            path = prefetch.result() if prefetch is not None else None  # the worker's, if it has it
            if path is None:
                path = optimum.shortest(self.scene, list(self.points), self.heading)
            else:
                optimum.remember("shortest", self.scene, *optimum.rounded(self.points, self.heading), path)
            self._lazy["shortest"] = path
        return self._lazy["shortest"]


@dataclass
class RobotState:
    """The robot and the episode's running figures; ``stage`` k means targets[:k] are reached."""

    x: float
    y: float
    heading: float
    speed: float = 0.0
    curvature: float = 0.0
    stage: int = 0
    time: float = 0.0
    distance: float = 0.0
    cost: float = 0.0
    steps: int = 0
    clearance: float = math.inf  # to the nearest obstacle, now
    min_clearance: float = math.inf
    done: bool = False


@dataclass(frozen=True)
class Command:
    """A decoded action: the speed and curvature driven, the rollover limit there and what it did."""

    speed: float
    curvature: float
    limit: float
    limited: bool
    rollover: bool


@dataclass(frozen=True)
class Motion:
    """One step's motion and what it met: the piece driven (None if standing), its clearance, the arrival."""

    command: Command
    piece: Piece | None
    moved: float
    elapsed: float
    clearance: float
    reached: bool
    collision: bool
    out_of_bounds: bool
    end: tuple[float, float, float]

    @property
    def violation(self) -> bool:
        return self.collision or self.command.rollover or self.out_of_bounds

    @property
    def cost(self) -> float:
        return float(self.collision) + float(self.command.rollover) + float(self.out_of_bounds)


class Cause(IntEnum):
    """Why an episode ended: ``info["cause"]``, an int (so that batching clients stack it like any other
    figure), ``NONE`` while the episode goes on. ``str(cause)`` is its name (``"goal"``, ``"collision"``...,
    ``""`` for NONE), and a cause compares equal to its name too (``info["cause"] == "goal"``, as in 0.1,
    where it was a string). The compiled loops use the same codes."""

    NONE = 0
    GOAL = 1
    COLLISION = 2
    ROLLOVER = 3
    OUT_OF_BOUNDS = 4
    TIME_LIMIT = 5

    def __str__(self) -> str:
        return "" if self is Cause.NONE else self.name.lower()

    def __format__(self, spec: str) -> str:  # f"{cause:>10}" formats its name
        return format(str(self), spec)

    def __eq__(self, other) -> bool:
        return str(self) == other if isinstance(other, str) else int.__eq__(self, other)

    def __ne__(self, other) -> bool:
        return not self == other

    __hash__ = int.__hash__

    @classmethod
    def of(cls, value) -> "Cause":
        """The cause ``value`` names: a code (int, numpy int) or a name (``"goal"``, ...; ``""`` is NONE)."""
        if isinstance(value, str):
            for cause in cls:
                if str(cause) == value:
                    return cause
            raise ValueError(f"unknown cause {value!r}; one of {[str(c) for c in cls if c]}")
        return cls(int(value))


#: What a figure that does not exist is reported as, in every info (never NaN, which batching libraries
#: refuse): the optimum and the ratios of an episode that has not succeeded (yet, or at all).
NO_VALUE = -1.0


def episode_summary(state: RobotState, episode: Episode, cause: Cause, optimal_time: str = "fastest") -> dict:
    """The end-of-episode figures. A successful episode is judged against the optimum for its start,
    heading and goal (computed beside it, :mod:`sweeper_env.env.yardstick`); a failed one reports
    :data:`NO_VALUE` there (``env.unwrapped.optimum`` gives it on demand), and so does a success from a
    heading the planner finds no path from."""
    cause = Cause(cause)
    success = cause == Cause.GOAL
    best_length = best_time = NO_VALUE
    if not success:
        episode.withdraw()
    else:
        try:
            best_length = episode.shortest.length
            best_time = episode.optimum["time"] if optimal_time == "fastest" else episode.shortest.duration(episode.scene.max_speed)
        except PlanningError:
            best_length = best_time = NO_VALUE  # a heading the planner finds no path from: no yardstick
    known = best_time != NO_VALUE
    return {
        "is_success": success, "cause": cause, "path_length": state.distance, "path_time": state.time,
        "start_distance": episode.start_distance, "optimal_length": best_length, "optimal_time": best_time,
        "length_ratio": state.distance / best_length if known else NO_VALUE,
        "time_ratio": state.time / best_time if known else NO_VALUE,
        "min_clearance": state.min_clearance, "total_cost": state.cost,
    }
