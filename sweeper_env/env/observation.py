"""The observation: one list of named parts, from which the space and every layout are derived.

Each :class:`Part` has a name, a size, bounds and a function of the environment. ``"flat"`` concatenates
the parts in order; ``"dict"`` keeps them by name in the same order (so Gymnasium's FlattenObservation of
the dict equals the flat vector); ``"goal"`` is Gymnasium-Robotics' layout for goal-conditioned learning
(HER): ``observation`` (every part that does not depend on the goal), ``achieved_goal`` (the position) and
``desired_goal`` (the next target), the last two in :func:`goal_scale` units. Adding a part is adding one
entry to :func:`default_parts`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
from gymnasium import spaces

from sweeper_env.robot import speed_limit


@dataclass(frozen=True)
class Part:
    """A named slice of the observation: ``size`` values in [``low``, ``high``].

    ``values(env)`` computes them for a :class:`SweeperEnv`; ``batch(venv)`` for every robot of a
    :class:`SweeperVectorEnv` at once, as an (N, size) array, with the same arithmetic.
    """

    name: str
    size: int
    low: float
    high: float
    values: Callable[[object], Sequence[float]]
    batch: Callable[[object], np.ndarray]


def _position(env) -> tuple:
    x0, y0, x1, y1 = env.scene.bounds
    st = env.state
    return 2 * (st.x - x0) / (x1 - x0) - 1, 2 * (st.y - y0) / (y1 - y0) - 1


def _heading(env) -> tuple:
    return math.cos(env.state.heading), math.sin(env.state.heading)


def _speed(env) -> tuple:
    return (env.state.speed / env.v0,)


def _curvature(env) -> tuple:
    return (env.state.curvature / env.k_max,)


def _speed_limit(env) -> tuple:
    k = env.state.curvature
    return ((speed_limit(1.0 / abs(float(k)), env.v0) if k != 0.0 else env.v0) / env.v0,)


def _goal(env) -> tuple:
    """The next target in the robot frame: (forward, left, distance) / diagonal, the bearing's cos and sin.

    The bearing stays informative up close, where the scaled offsets shrink to nothing.
    """
    st = env.state
    target = env.episode.targets[min(st.stage, len(env.episode.targets) - 1)]
    c, s = math.cos(st.heading), math.sin(st.heading)
    dx, dy = target[0] - st.x, target[1] - st.y
    forward, left = c * dx + s * dy, -s * dx + c * dy
    dist = math.hypot(forward, left)
    cb, sb = (forward / dist, left / dist) if dist > 0 else (1.0, 0.0)
    diag = env.diagonal
    return forward / diag, left / diag, dist / diag, cb, sb


def _lidar(env) -> np.ndarray:
    return env.lidar_ranges() / env.lidar_range


def _position_batch(v) -> np.ndarray:
    x0, y0, x1, y1 = v.scene.bounds
    return np.stack([2 * (v.x - x0) / (x1 - x0) - 1, 2 * (v.y - y0) / (y1 - y0) - 1], axis=1)


def _heading_batch(v) -> np.ndarray:
    return np.stack([np.cos(v.heading), np.sin(v.heading)], axis=1)


def _speed_batch(v) -> np.ndarray:
    return (v.speed / v.v0)[:, None]


def _curvature_batch(v) -> np.ndarray:
    return (v.curvature / v.k_max)[:, None]


def _speed_limit_batch(v) -> np.ndarray:
    k = v.curvature
    with np.errstate(divide="ignore"):
        limit = np.where(k != 0.0, speed_limit(1.0 / np.abs(k), v.v0), v.v0)
    return (limit / v.v0)[:, None]


def _goal_batch(v) -> np.ndarray:
    target = v.next_target()
    c, s = np.cos(v.heading), np.sin(v.heading)
    dx, dy = target[:, 0] - v.x, target[:, 1] - v.y
    forward, left = c * dx + s * dy, -s * dx + c * dy
    dist = np.hypot(forward, left)
    safe = np.where(dist > 0, dist, 1.0)
    cb, sb = np.where(dist > 0, forward / safe, 1.0), np.where(dist > 0, left / safe, 0.0)
    return np.stack([forward / v.diagonal, left / v.diagonal, dist / v.diagonal, cb, sb], axis=1)


def _lidar_batch(v) -> np.ndarray:
    return v.lidar_ranges() / v.lidar_range


def _route(env) -> tuple:
    """The shortest route's next corner in the robot frame: its bearing's cos and sin, its distance / diagonal."""
    st = env.state
    corner = env.episode.distance_to_go.first_corner(st.x, st.y, min(st.stage, len(env.episode.targets) - 1))
    return _bearing(corner[0] - st.x, corner[1] - st.y, st.heading, env.diagonal)


def _bearing(dx, dy, heading, diagonal):
    c, s = np.cos(heading), np.sin(heading)
    forward, left = c * dx + s * dy, -s * dx + c * dy
    dist = np.hypot(forward, left)
    safe = np.where(dist > 0, dist, 1.0)
    return np.where(dist > 0, forward / safe, 1.0), np.where(dist > 0, left / safe, 0.0), dist / diagonal


def _route_batch(v) -> np.ndarray:
    corner = v.route_corners()
    return np.stack(_bearing(corner[:, 0] - v.x, corner[:, 1] - v.y, v.heading, v.diagonal), axis=1)


def route_part() -> Part:
    """The route hint (``route_hint=True``): where the shortest route to the next target turns first.

    The issue that asked for a generalist allowed "the goal's bearing relative to the planner's first
    corner"; this is that corner, not the path: from it on the policy still has to find its way.
    """
    return Part("route", 3, -1.0, 1.0, _route, _route_batch)


def default_parts(n_rays: int) -> list[Part]:
    """The parts of the observation, in the flat vector's order."""
    return [
        Part("position", 2, -1.0, 1.0, _position, _position_batch),
        Part("heading", 2, -1.0, 1.0, _heading, _heading_batch),
        Part("speed", 1, 0.0, 1.0, _speed, _speed_batch),
        Part("curvature", 1, -1.0, 1.0, _curvature, _curvature_batch),
        Part("speed_limit", 1, 0.0, 1.0, _speed_limit, _speed_limit_batch),
        Part("goal", 5, -1.0, 1.0, _goal, _goal_batch),
        Part("lidar", n_rays, 0.0, 1.0, _lidar, _lidar_batch),
    ]


LAYOUTS = ("flat", "dict", "goal")
#: Parts that depend on where the goal is: a goal-conditioned layout leaves them out of "observation".
GOAL_PARTS = ("goal", "route")


def goal_scale(bounds) -> tuple[np.ndarray, float]:
    """(centre, half size): a goal space point is (p - centre) / half size, the same scale on both axes."""
    x0, y0, x1, y1 = bounds
    return np.array([(x0 + x1) / 2, (y0 + y1) / 2]), max(x1 - x0, y1 - y0) / 2


class Observation:
    """The observation space and ``observe(env)`` of one layout, both from the same parts."""

    def __init__(self, parts: list[Part], layout: str = "flat"):
        if layout not in LAYOUTS:
            raise ValueError(f"unknown obs_mode {layout!r}; use one of {list(LAYOUTS)}")
        self.parts = parts
        self.layout = layout
        self.size = sum(p.size for p in parts)
        self.low = np.concatenate([np.full(p.size, p.low) for p in parts] or [np.zeros(0)])
        self.high = np.concatenate([np.full(p.size, p.high) for p in parts] or [np.zeros(0)])
        ends = np.cumsum([p.size for p in parts]).tolist()
        self._slices = [slice(e - p.size, e) for p, e in zip(parts, ends)]
        if layout == "flat":
            self.space = spaces.Box(self.low.astype(np.float32), self.high.astype(np.float32), dtype=np.float32)
        elif layout == "dict":  # a sequence keeps the order (a plain dict would be sorted by key)
            self.space = spaces.Dict([(p.name, spaces.Box(p.low, p.high, (p.size,), np.float32)) for p in parts])
        else:
            keep = [s for p, s in zip(parts, self._slices) if p.name not in GOAL_PARTS]
            self._kept = np.concatenate([np.arange(s.start, s.stop) for s in keep]) if keep else np.zeros(0, int)
            goal = spaces.Box(-1.5, 1.5, (2,), np.float64)  # a point of the scene, with room for leaving it
            self.space = spaces.Dict([
                ("observation", spaces.Box(self.low[self._kept].astype(np.float32), self.high[self._kept].astype(np.float32), dtype=np.float32)),
                ("achieved_goal", goal), ("desired_goal", goal)])

    def observe(self, env):
        # one buffer and one clip for the whole vector: per-part array calls cost more than the parts
        flat = np.empty(self.size)
        for p, s in zip(self.parts, self._slices):
            flat[s] = p.values(env)
        np.clip(flat, self.low, self.high, out=flat)
        flat = flat.astype(np.float32)
        if self.layout == "dict":
            return {p.name: flat[s] for p, s in zip(self.parts, self._slices)}
        if self.layout == "goal":
            achieved, desired = env.goal_pair()
            return {"observation": flat[self._kept], "achieved_goal": achieved, "desired_goal": desired}
        return flat

    def observe_batch(self, venv):
        """The observations of every robot of a vector env, stacked (N, size) (or a dict of such)."""
        flat = np.empty((venv.num_envs, self.size))
        for p, s in zip(self.parts, self._slices):
            flat[:, s] = p.batch(venv)
        np.clip(flat, self.low, self.high, out=flat)
        flat = flat.astype(np.float32)
        if self.layout == "dict":
            return {p.name: flat[:, s] for p, s in zip(self.parts, self._slices)}
        if self.layout == "goal":
            achieved, desired = venv.goal_pair()
            return {"observation": flat[:, self._kept], "achieved_goal": achieved, "desired_goal": desired}
        return flat

    def index(self, name: str) -> slice:
        """Where part ``name`` sits in the flat vector."""
        for p, s in zip(self.parts, self._slices):
            if p.name == name:
                return s
        raise KeyError(f"no observation part {name!r}; parts are {[p.name for p in self.parts]}")
