"""The observation: one list of named parts, from which the space and every layout are derived.

Each :class:`Part` has a name, a size, bounds and a function of the environment. ``"flat"`` concatenates
the parts in order; ``"dict"`` keeps them by name in the same order (so Gymnasium's FlattenObservation of
the dict equals the flat vector); ``"goal"`` is Gymnasium-Robotics' layout for goal-conditioned learning
(HER): ``observation`` (every part that does not depend on the goal), ``achieved_goal`` (the position) and
``desired_goal`` (the next target), the last two in :func:`goal_scale` units. Adding a part is adding one
entry to :func:`default_parts`.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial
from typing import Callable

import numpy as np
from gymnasium import spaces

from sweeper_env import kernels
from sweeper_env.robot import speed_limit
from sweeper_env.world import ray_offsets


@dataclass(frozen=True)
class Part:
    """A named slice of the observation: ``size`` values in [``low``, ``high``].

    ``batch(core)`` computes them for every robot of a :class:`~sweeper_env.env.core.SweeperCore` at once,
    as an (N, size) array (the single env is the core at N = 1).
    """

    name: str
    size: int
    low: float
    high: float
    batch: Callable[[object], np.ndarray]


def _position(c) -> np.ndarray:
    x0, y0, x1, y1 = c.scene.bounds
    return np.stack([2 * (c.x - x0) / (x1 - x0) - 1, 2 * (c.y - y0) / (y1 - y0) - 1], axis=1)


def _heading(c) -> np.ndarray:
    return np.stack([np.cos(c.heading), np.sin(c.heading)], axis=1)


def _speed(c) -> np.ndarray:
    return (c.speed / c.v0)[:, None]


def _curvature(c) -> np.ndarray:
    return (c.curvature / c.k_max)[:, None]


def _speed_limit(c) -> np.ndarray:
    k = c.curvature
    with np.errstate(divide="ignore"):
        limit = np.where(k != 0.0, speed_limit(1.0 / np.abs(k), c.v0), c.v0)
    return (limit / c.v0)[:, None]


def _goal(c) -> np.ndarray:
    """The next target in the robot frame: (forward, left, distance) / diagonal, the bearing's cos and sin.

    The bearing stays informative up close, where the scaled offsets shrink to nothing.
    """
    target = c.next_target()
    forward, left, dist, cb, sb = _frame(target[:, 0] - c.x, target[:, 1] - c.y, c.heading)
    return np.stack([forward / c.diagonal, left / c.diagonal, dist / c.diagonal, cb, sb], axis=1)


def _lidar(c) -> np.ndarray:
    return c.lidar_ranges() / c.lidar_range


def _frame(dx, dy, heading):
    """An offset (dx, dy) in the robot frame: forward, left, distance, and the bearing's cos and sin."""
    cos_h, sin_h = np.cos(heading), np.sin(heading)
    forward, left = cos_h * dx + sin_h * dy, -sin_h * dx + cos_h * dy
    dist = np.hypot(forward, left)
    safe = np.where(dist > 0, dist, 1.0)
    return forward, left, dist, np.where(dist > 0, forward / safe, 1.0), np.where(dist > 0, left / safe, 0.0)


def _route(c) -> np.ndarray:
    """The shortest route's next corner in the robot frame: its bearing's cos and sin, its distance / diagonal."""
    corner = c.route_corners()
    _, _, dist, cb, sb = _frame(corner[:, 0] - c.x, corner[:, 1] - c.y, c.heading)
    return np.stack([cb, sb, dist / c.diagonal], axis=1)


def route_part() -> Part:
    """The route hint (``route_hint=True``): where the shortest route to the next target turns first.

    The issue that asked for a generalist allowed "the goal's bearing relative to the planner's first
    corner"; this is that corner, not the path: from it on the policy still has to find its way.
    """
    return Part("route", 3, -1.0, 1.0, _route)


def _movers(c, k: int) -> np.ndarray:
    from sweeper_env.env import moving

    return moving.nearest_movers(c, k)


def _lidar_rate(c) -> np.ndarray:
    return c.lidar_rates()


def movers_part(k: int) -> Part:
    """The ``k`` nearest movers (``observe_movers=k``): presence, offset and velocity in the robot frame, size;
    HighwayEnv's kinematics observation, padded with zeros (:func:`sweeper_env.env.moving.nearest_movers`)."""
    from sweeper_env.env.moving import MOVER_FEATURES

    return Part("movers", MOVER_FEATURES * k, -1.0, 1.0, partial(_movers, k=k))


def lidar_rate_part(n_rays: int) -> Part:
    """Each ray's range change over the last step / lidar range (``lidar_rate=True``): how fast things close in."""
    return Part("lidar_rate", n_rays, -1.0, 1.0, _lidar_rate)


def default_parts(n_rays: int) -> list[Part]:
    """The parts of the observation, in the flat vector's order."""
    return [
        Part("position", 2, -1.0, 1.0, _position),
        Part("heading", 2, -1.0, 1.0, _heading),
        Part("speed", 1, 0.0, 1.0, _speed),
        Part("curvature", 1, -1.0, 1.0, _curvature),
        Part("speed_limit", 1, 0.0, 1.0, _speed_limit),
        Part("goal", 5, -1.0, 1.0, _goal),
        Part("lidar", n_rays, 0.0, 1.0, _lidar),
    ]


#: Parts added after the default ones (and the route hint) in every env made from now on: the place to add
#: an observation part without editing :func:`default_parts` (``docs/architecture.md``).
EXTRA_PARTS: list[Part] = []
#: The parts the compiled observation (:func:`sweeper_env.kernels.step.observe`) computes in one loop, in
#: this order, when an observation starts with them (the route hint may follow); other parts come from their
#: own batch functions.
COMPILED_PARTS = {"position": _position, "heading": _heading, "speed": _speed, "curvature": _curvature,
                  "speed_limit": _speed_limit, "goal": _goal, "lidar": _lidar}
LAYOUTS = ("flat", "dict", "goal")
#: Stands in for the route corners where the compiled observation has no route hint to compute.
_NO_CORNERS = np.zeros((1, 2))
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
        names = list(COMPILED_PARTS)
        head = [p.name for p in parts[:len(names)]] == names and all(p.batch is COMPILED_PARTS[p.name] for p in parts[:len(names)])
        #: how many leading parts the compiled loop computes (0: none; the route hint may be the last of them)
        self.compiled_parts = 0
        if head and kernels.AVAILABLE:
            route = len(parts) > len(names) and parts[len(names)].name == "route" and parts[len(names)].batch is _route
            self.compiled_parts = len(names) + int(route)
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

    def observe(self, core):
        """The observations of every robot of ``core``, stacked (N, size) (or a dict of such)."""
        if self.compiled_parts and core.compiled:
            flat = self._observe_compiled(core)
        else:
            # one buffer and one clip for all parts: per-part array calls cost more than the parts
            flat = np.empty((core.n, self.size))
            for p, s in zip(self.parts, self._slices):
                flat[:, s] = p.batch(core)
            np.clip(flat, self.low, self.high, out=flat)
            flat = flat.astype(np.float32)
        if self.layout == "dict":
            return {p.name: flat[:, s] for p, s in zip(self.parts, self._slices)}
        if self.layout == "goal":
            achieved, desired = core.goal_pair()
            return {"observation": flat[:, self._kept], "achieved_goal": achieved, "desired_goal": desired}
        return flat

    def _observe_compiled(self, core) -> np.ndarray:
        """The flat observations, the leading default parts from one compiled loop (the same arithmetic as
        their batch functions), any others from theirs."""
        from sweeper_env.kernels import step as ks

        cfg = core.config
        route = self.compiled_parts > len(COMPILED_PARTS)
        out = np.empty((core.n, self.size), np.float32)
        ks.observe(core.state_f, core.state_i, core.targets, core.n_targets, core.route_corners() if route else _NO_CORNERS,
                   route, ray_offsets(cfg.n_rays, cfg.lidar_fov), core.params, *core.world.lidar_arrays, self.low,
                   self.high, np.empty((3, cfg.n_rays)), out)
        if cfg.has_movers:  # the compiled lidar sees the static world; the movers are each robot's own
            from sweeper_env.env import moving

            lidar = self.index("lidar")
            out[:, lidar] = moving.patch_ranges(core, out[:, lidar].astype(np.float64), cfg.lidar_range)
        for p, s in zip(self.parts[self.compiled_parts:], self._slices[self.compiled_parts:]):
            out[:, s] = np.clip(p.batch(core), self.low[s], self.high[s])
        return out

    def row(self, batch, i: int = 0):
        """Robot ``i``'s observation out of a batched one (what a single env returns)."""
        if isinstance(batch, dict):
            return {k: v[i] for k, v in batch.items()}
        return batch[i]

    def index(self, name: str) -> slice:
        """Where part ``name`` sits in the flat vector."""
        for p, s in zip(self.parts, self._slices):
            if p.name == name:
                return s
        raise KeyError(f"no observation part {name!r}; parts are {[p.name for p in self.parts]}")
