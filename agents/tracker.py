"""The expert baseline: a controller that drives the env along the planner's fastest path.

Feed-forward from the path (its speed law and curvature) plus feedback: each control period it picks the
one constant-curvature arc from the robot's true pose through the path point one period ahead (pure
pursuit), at the fastest speed the rollover law and the path allow. Constant controls cannot follow a
line-to-arc junction exactly inside one period, so the path is planned with ``margin`` extra clearance.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .base import Agent
from sweeper_env.env import optimum
from sweeper_env.planner import PlanningError
from sweeper_env.pieces import Arc
from sweeper_env.planner.path import Path
from sweeper_env.robot import speed_limit


class Tracker(Agent):
    """Pure pursuit of the fastest path; reads only the env's public views (pose, episode, limits)."""

    kind = "tracker"

    def __init__(self, margin: float = 0.3, lookahead_periods: float = 1.0):
        self.margin = margin
        self.lookahead = lookahead_periods
        self.path: Path | None = None

    def reset(self, env) -> Path | None:
        """Plan the episode; None (and the robot stands still) where no legal path leaves its start pose."""
        base = env.unwrapped
        try:
            self.path = self.plan(base.scene, list(base.episode.points), base.episode.heading)
        except PlanningError:
            self.path = None  # the 1 drawn heading in 1,000 the planner finds no path from
            return None
        self._samples = self.path.sample(0.25)
        seg = np.hypot(*np.diff(self._samples, axis=0).T)
        self._s = np.concatenate([[0.0], np.cumsum(seg)])
        # speed and curvature of the path at each sample, to read ahead
        self._vmax = np.full(len(self._samples), base.v0)
        s0 = 0.0
        for piece in self.path.pieces:
            sel = (self._s >= s0 - 1e-9) & (self._s <= s0 + piece.length + 1e-9)
            if isinstance(piece, Arc):
                self._vmax[sel] = np.minimum(self._vmax[sel], speed_limit(piece.radius, base.v0))
            s0 += piece.length
        self._index = 0
        return self.path

    def plan(self, scene, points, heading: float) -> Path:
        """The fastest path with ``margin`` extra clearance, or as much of it as the start, the targets and
        the way between leave room for (halving it down to none, near obstacles)."""
        margin = self.margin
        while True:
            try:
                wider = dataclasses.replace(scene, clearance=scene.clearance + margin)
                return Path.from_dicts(optimum.fastest(wider, points, heading)["pieces"])
            except ValueError:  # SceneError (a point inside the wider margin) or PlanningError
                if margin <= 0:
                    raise
                margin = margin / 2 if margin > 0.01 else 0.0

    def act(self, obs, env) -> np.ndarray:
        base = env.unwrapped
        if self.path is None:
            return np.array([-1.0, 0.0])
        x, y, h = base.pose
        # progress: nearest sample ahead of the last one (the path never doubles back within a window)
        window = slice(self._index, min(self._index + 400, len(self._samples)))
        d = np.hypot(self._samples[window, 0] - x, self._samples[window, 1] - y)
        self._index += int(np.argmin(d))
        s_here = self._s[self._index]
        # speed over the coming period: the slowest the path allows there
        ahead = (self._s >= s_here) & (self._s <= s_here + base.v0 * base.dt * self.lookahead + 1e-9)
        v = float(self._vmax[ahead].min()) if ahead.any() else base.v0
        target_s = s_here + v * base.dt * self.lookahead
        j = min(int(np.searchsorted(self._s, target_s)), len(self._samples) - 1)
        if j >= len(self._samples) - 1:
            tx, ty = self.path.end  # the goal itself
        else:
            tx, ty = self._samples[j]
        dx, dy = tx - x, ty - y
        dist = math.hypot(dx, dy)
        alpha = math.atan2(dy, dx) - h
        alpha = (alpha + math.pi) % (2 * math.pi) - math.pi
        kappa = 2.0 * math.sin(alpha) / max(dist, 1e-9)  # the arc tangent to the heading through the target
        kappa = float(np.clip(kappa, -base.k_max, base.k_max))
        if kappa != 0.0:
            v = min(v, speed_limit(1.0 / abs(kappa), base.v0) * (1 - 1e-9))
        return np.array([2.0 * v / base.v0 - 1.0, kappa / base.k_max], dtype=np.float64)


def run_episode(env, agent: Agent, seed: int | None = None, options=None, max_steps: int = 100_000):
    """One episode of ``agent``; returns (final info, trajectory (N, 2))."""
    obs, _ = env.reset(seed=seed, options=options)
    agent.reset(env)
    for _ in range(max_steps):
        obs, _, term, trunc, info = env.step(agent.act(obs, env))
        if term or trunc:
            return info, np.array(env.unwrapped.trail)
    raise RuntimeError("episode did not end")
