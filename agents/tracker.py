"""The expert baseline: a controller that drives the env along the planner's fastest path.

Feed-forward from the path (its speed law and curvature) plus feedback: each control period it picks the
one constant-curvature arc from the robot's true pose through the path point one period ahead (pure
pursuit), at the fastest speed the rollover law and the path allow. Constant controls cannot follow a
line-to-arc junction exactly inside one period, so the path is planned with ``margin`` extra clearance.

With ``replan`` set, the tracker is an expert for any state, not only for its own path: when the robot is
farther than ``replan`` from the path, or heads off it by more than :data:`REPLAN_HEADING`, it plans the
fastest path again from the robot's pose and heading. Imitation (DAgger) labels with it the states a
cloned policy drifts into; pure pursuit of the old path would label them with a hard turn back to it.
"""

from __future__ import annotations

import math

import numpy as np

from .base import Agent
from sweeper_env.env import optimum
from sweeper_env.planner import PlanningError
from sweeper_env.pieces import Arc
from sweeper_env.planner.path import Path
from sweeper_env.robot import speed_limit

#: With ``replan``: a heading off the path's by more than this (radians) plans again.
REPLAN_HEADING = 0.35
#: Steps to wait before trying again where no path leaves the robot's pose.
REPLAN_RETRY_STEPS = 5


class Tracker(Agent):
    """Pure pursuit of the fastest path; reads only the env's public views (pose, episode, limits)."""

    kind = "tracker"

    def __init__(self, margin: float = 0.3, lookahead_periods: float = 1.0, replan: float | None = None):
        self.margin = margin
        self.lookahead = lookahead_periods
        self.replan = replan
        self.path: Path | None = None

    def reset(self, env) -> Path | None:
        """Plan the episode; None (and the robot stands still) where no legal path leaves its start pose."""
        base = env.unwrapped
        try:
            self.path = self.plan(base.scene, list(base.episode.points), base.episode.heading)
        except PlanningError:
            self.path = None  # the 1 drawn heading in 1,000 the planner finds no path from
            return None
        self._follow(self.path, base.v0)
        self._retry_at = 0
        return self.path

    def _follow(self, path: Path, v0: float) -> None:
        """Sample ``path`` with its speed limit and heading, to read ahead from the nearest sample."""
        self.path = path
        self._samples = self.path.sample(0.25)
        seg = np.hypot(*np.diff(self._samples, axis=0).T)
        self._s = np.concatenate([[0.0], np.cumsum(seg)])
        d = np.diff(self._samples, axis=0)
        self._heading = np.arctan2(d[:, 1], d[:, 0]) if len(d) else np.zeros(0)
        # speed and curvature of the path at each sample, to read ahead
        self._vmax = np.full(len(self._samples), v0)
        s0 = 0.0
        for piece in self.path.pieces:
            sel = (self._s >= s0 - 1e-9) & (self._s <= s0 + piece.length + 1e-9)
            if isinstance(piece, Arc) and piece.length > 1e-6:  # a zero-length arc (a fastest path's
                # degenerate first turn, of any radius) asks no speed of anyone
                self._vmax[sel] = np.minimum(self._vmax[sel], speed_limit(piece.radius, v0))
            s0 += piece.length
        self._index = 0

    def _off_path(self, x: float, y: float, h: float, distance: float) -> bool:
        """Whether the robot is farther than ``replan`` from the path or heads off it by more than
        :data:`REPLAN_HEADING`."""
        if distance > self.replan:
            return True
        if self._index >= len(self._heading):
            return False
        error = (h - self._heading[self._index] + math.pi) % (2 * math.pi) - math.pi
        return abs(error) > REPLAN_HEADING

    def _replan(self, env) -> bool:
        """The fastest path from the robot's pose and heading through the targets still ahead (kept as it was
        where none leaves this pose; tried again a few steps on)."""
        base = env.unwrapped
        x, y, h = base.pose
        st = base.state
        if st.steps < self._retry_at:
            return False
        try:
            path = self.plan(base.scene, [np.array([x, y]), *base.episode.targets[st.stage:]], h)
        except (PlanningError, ValueError):
            self._retry_at = st.steps + REPLAN_RETRY_STEPS
            return False
        self._follow(path, base.v0)
        return True

    def plan(self, scene, points, heading: float) -> Path:
        """The fastest path with ``margin`` extra clearance, or as much of it as the start, the targets and
        the way between leave room for (halving it down to none, near obstacles)."""
        margin = self.margin
        while True:
            try:
                return Path.from_dicts(optimum.fastest(scene, points, heading, margin=margin)["pieces"])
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
        if self.replan is not None and self._off_path(x, y, h, float(d.min())):
            self._replan(env)  # a new path starts at the robot, at sample 0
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
