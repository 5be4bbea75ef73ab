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
#: Among movers: the extra distance the tracker's plans keep from them (units), and how far (arc length)
#: the robot may fall off its speed profile before it plans again.
MOVER_MARGIN = 2.0
PROFILE_SLACK = 3.0


class Tracker(Agent):
    """Pure pursuit of the fastest path; reads only the env's public views (pose, episode, limits)."""

    kind = "tracker"

    def __init__(self, margin: float = 0.3, lookahead_periods: float = 1.0, replan: float | None = None):
        self.margin = margin
        self.lookahead = lookahead_periods
        self.replan = replan
        self.path: Path | None = None

    def reset(self, env) -> Path | None:
        """Plan the episode; None (and the robot stands still) where no legal path leaves its start pose.
        Among movers (``base.config.has_movers``) the plan is the baseline's: a route and a speed profile
        (:mod:`sweeper_env.planner.moving`), followed in time and planned again where it must be."""
        base = env.unwrapped
        self.timed = None
        if base.config.has_movers:
            return self._reset_moving(base)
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

    # -- among movers: the baseline's route and speed profile, followed in time ------------------------

    def _plan_moving(self, base, start, heading: float, t0: float):
        """The baseline plan from (start, heading) at time ``t0`` through the targets still ahead, with the
        static ``margin`` (or as much of it as the points leave room for, as :meth:`plan`) and
        :data:`MOVER_MARGIN` from the movers; None where there is none."""
        from sweeper_env.planner.moving import baseline

        st = base.state
        points = [np.asarray(start, float), *base.episode.targets[st.stage:]]
        margin = self.margin
        while True:
            try:
                return baseline(optimum.widened(base.scene, margin), points, heading, base.episode.movers, base.dt,
                                t0=t0, mover_margin=MOVER_MARGIN + self.margin - margin, deadline=base.episode.time_limit)
            except (PlanningError, ValueError):
                if margin <= 0:
                    return None
                margin = margin / 2 if margin > 0.01 else 0.0

    def _reset_moving(self, base) -> Path | None:
        plan = self._plan_moving(base, base.episode.start, base.episode.heading, 0.0)
        self._retry_at = 0
        if plan is None:
            self.path = None
            return None
        self._take(plan, base.v0)
        return self.path

    def _take(self, plan, v0: float) -> None:
        self.timed = plan
        self._follow(plan.path, v0)

    def _act_moving(self, base) -> np.ndarray:
        """Pure pursuit of the plan's path at the speed that keeps to its profile; planned again (from the pose
        and time now) when the robot is off the profile by more than :data:`PROFILE_SLACK` or the coming
        period would come closer than the clearance plus half the mover margin to a mover."""
        from sweeper_env.env.moving import MoverState

        x, y, h = base.pose
        st = base.state
        t = st.time
        window = slice(self._index, min(self._index + 400, len(self._samples)))
        d = np.hypot(self._samples[window, 0] - x, self._samples[window, 1] - y)
        self._index += int(np.argmin(d))
        s_here = self._s[self._index]
        plan = self.timed
        v, kappa = self._command(base, plan, s_here, t, x, y, h)
        states = getattr(self, "_mover_state", None)
        if states is None or states[0] is not base.episode:
            self._mover_state = states = (base.episode, MoverState(base.episode.movers))
        limit = base.scene.clearance + base.safety_margin + MOVER_MARGIN / 2
        off = abs(float(plan.s_at(t)[0]) - s_here) > PROFILE_SLACK
        unsafe = states[1].period_clearance(x, y, h, v, kappa, t, base.dt, limit) < limit
        if (off or unsafe) and st.steps >= self._retry_at:
            new = self._plan_moving(base, (x, y), h, t)
            if new is not None:
                self._take(new, base.v0)
                v, kappa = self._command(base, new, 0.0, t, x, y, h)
            else:
                self._retry_at = st.steps + REPLAN_RETRY_STEPS
        if unsafe and states[1].period_clearance(x, y, h, 0.0, 0.0, t, base.dt, limit) >= limit:
            if states[1].period_clearance(x, y, h, v, kappa, t, base.dt, limit) < limit:
                v = 0.0  # nothing better: wait where waiting is safe
        return np.array([2.0 * v / base.v0 - 1.0, kappa / base.k_max], dtype=np.float64)

    def _command(self, base, plan, s_here: float, t: float, x: float, y: float, h: float) -> tuple[float, float]:
        """(speed, curvature) for the coming period: the speed that reaches the profile's arc length at its end
        (at most the path's limit there), steering by pure pursuit."""
        want = float(plan.s_at(t + base.dt)[0])
        ahead = (self._s >= s_here) & (self._s <= s_here + base.v0 * base.dt + 1e-9)
        vmax = float(self._vmax[ahead].min()) if ahead.any() else base.v0
        v = float(np.clip((want - s_here) / base.dt, 0.0, vmax))
        look = s_here + max(v, 0.5) * base.dt * self.lookahead
        j = min(int(np.searchsorted(self._s, look)), len(self._samples) - 1)
        tx, ty = self.path.end if j >= len(self._samples) - 1 else self._samples[j]
        dist = math.hypot(tx - x, ty - y)
        alpha = (math.atan2(ty - y, tx - x) - h + math.pi) % (2 * math.pi) - math.pi
        kappa = float(np.clip(2.0 * math.sin(alpha) / max(dist, 1e-9), -base.k_max, base.k_max))
        if kappa != 0.0:
            v = min(v, speed_limit(1.0 / abs(kappa), base.v0) * (1 - 1e-9))
        return v, kappa

    def act(self, obs, env) -> np.ndarray:
        base = env.unwrapped
        if self.path is None:
            return np.array([-1.0, 0.0])
        if self.timed is not None:
            return self._act_moving(base)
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
