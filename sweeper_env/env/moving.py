"""The env's rules for moving obstacles, applied by the core to every robot whose episode has movers.

Each robot's movers live in a Pymunk space of their own as kinematic bodies (position and velocity set from
their trajectories at the robot's episode time; robots of one vector env are at different times). After the
drive phase of a step, :func:`check_period` measures each robot's motion over the period it drove against
its movers, at every instant (:func:`sweeper_env.scene.movers.min_distance`, certified to 1e-6): closer than
the collision limit is a collision, as with a static obstacle, also for a robot standing still. The lidar sees
the movers where they are at the end of the step.
"""

from __future__ import annotations

import math

import numpy as np
import pymunk

from sweeper_env.env.rules import TOL
from sweeper_env.robot import integrate, integrate_batch
from sweeper_env.scene.movers import Mover, min_distance

#: Values per mover in the observation part ``movers``: presence, offset (2), velocity (2), size.
MOVER_FEATURES = 6
#: Pymunk's collision category of the mover shapes (what the reference lidar's queries look for).
MOVER_CATEGORY = 1 << 3


class MoverState:
    """One robot's movers as kinematic Pymunk bodies, synced to a time with :meth:`sync`."""

    def __init__(self, movers: tuple[Mover, ...]):
        self.movers = tuple(movers)
        self.space = pymunk.Space()
        self.bodies = []
        for m in self.movers:
            body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
            if m.shape == "disc":
                shape = pymunk.Circle(body, m.radius)
            else:
                shape = pymunk.Poly(body, [tuple(p) for p in m.vertices], radius=0.0)
            shape.filter = pymunk.ShapeFilter(categories=MOVER_CATEGORY)
            shape.mover = m
            self.space.add(body, shape)
            self.bodies.append(body)
        self.time = math.nan
        self.sync(0.0)

    def sync(self, t: float) -> None:
        """Put every body where its mover is at time ``t``, with its velocity then."""
        if t == self.time:
            return
        self.time = t
        for m, body in zip(self.movers, self.bodies):
            body.position = m.position_xy(t)
            body.velocity = m.velocity_xy(t)
            self.space.reindex_shapes_for_body(body)

    def centres(self) -> np.ndarray:
        """(K, 2): where the bodies are now."""
        return np.array([tuple(b.position) for b in self.bodies], float).reshape(-1, 2)

    def clearance(self, x: float, y: float) -> float:
        """Signed distance from (x, y) to the nearest mover now (inf without movers)."""
        best = math.inf
        for m, body in zip(self.movers, self.bodies):
            c = body.position
            best = min(best, m.distance_xy(x - c[0], y - c[1]))
        return best

    def ranges(self, x: float, y: float, dx: np.ndarray, dy: np.ndarray, max_range: float) -> np.ndarray:
        """Distance along each ray (unit directions) from (x, y) to the first mover now, capped at ``max_range``."""
        out = np.full(len(dx), float(max_range))
        for m, body in zip(self.movers, self.bodies):
            c = body.position
            if math.hypot(c[0] - x, c[1] - y) - m.radius >= max_range:
                continue  # out of reach now
            out = np.minimum(out, m.ray_hits(np.array([x, y]), dx, dy, self.time))
        return out

    def ranges_pymunk(self, x: float, y: float, angles: np.ndarray, max_range: float) -> np.ndarray:
        """The same ranges from Pymunk's ray queries on the bodies (the reference the tests hold :meth:`ranges` to)."""
        out = np.full(len(angles), float(max_range))
        mask = pymunk.ShapeFilter(mask=MOVER_CATEGORY)
        for k, a in enumerate(angles):
            end = (x + max_range * math.cos(a), y + max_range * math.sin(a))
            hit = self.space.segment_query_first((x, y), end, 0.0, mask)
            if hit is not None:
                out[k] = hit.alpha * max_range
        return out

    def period_clearance(self, x: float, y: float, heading: float, speed: float, curvature: float, t0: float,
                         elapsed: float, cutoff: float) -> float:
        """The smallest distance between the robot driving from (x, y, heading) at ``speed`` and ``curvature``
        over [t0, t0 + elapsed] and any mover, certified to 1e-6; inf where it is ``cutoff`` or more."""
        best = math.inf
        t1 = t0 + elapsed
        tm = (t0 + t1) / 2
        pmx, pmy, _ = integrate(x, y, heading, speed, curvature, elapsed / 2)
        point_at = accel = None
        for m in self.movers:
            # cheap first: the distance at mid-period less what the two can close in half a period
            cx, cy = m.position_xy(tm)
            near = m.distance_xy(pmx - cx, pmy - cy) - (speed + m.speed) * elapsed / 2
            if near >= min(cutoff, best):
                continue
            if point_at is None:
                point_at, accel = robot_motion(x, y, heading, speed, curvature, t0)
            d, _ = min_distance(m, point_at, t0, t1, speed, accel, cutoff=min(cutoff, best))
            best = min(best, d)
        return best if best < cutoff else math.inf


def robot_motion(x: float, y: float, heading: float, speed: float, curvature: float, t0: float):
    """``point_at(t)`` of a robot leaving (x, y, heading) at time ``t0`` at constant speed and curvature (the
    env's motion over a control period) and its acceleration."""
    def point_at(t):
        px, py, _ = integrate_batch(x, y, heading, speed, curvature, np.asarray(t, float) - t0)
        return np.stack([px, py], axis=-1)

    return point_at, speed * speed * abs(curvature)


def check_period(core, s, before: tuple[np.ndarray, ...], live: np.ndarray) -> None:
    """The movers' part of a step, after the drive (``before``: each robot's x, y, heading and time before it):
    the swept clearance, collisions, the cost, the clearance now and the stage, updated in place in the step
    ``s`` and the core's state. A collision with a mover undoes a stage advance of the same step (it ends the
    episode as a failure when violations terminate, as any collision)."""
    cfg = core.config
    x0, y0, h0, t0 = before
    cutoff = cfg.scene.clearance + core.world.near
    limit = cfg.clearance_limit
    for i in np.flatnonzero(live):
        state = core.mover_states[i]
        if state is None or not state.movers:
            continue
        c = state.period_clearance(float(x0[i]), float(y0[i]), float(h0[i]), float(s.speed[i]), float(s.curvature[i]),
                                   float(t0[i]), float(s.elapsed[i]), cutoff)
        state.sync(float(core.time[i]))
        here = state.clearance(float(core.x[i]), float(core.y[i]))
        core.here[i] = min(core.here[i], here)
        core.min_clearance[i] = min(core.min_clearance[i], core.here[i], c)
        if c < s.clearance[i]:
            s.clearance[i] = c
        if c < limit - TOL and not s.collision[i]:
            already = bool(s.rollover[i] or s.out_of_bounds[i])
            s.collision[i] = True
            s.cost[i] += 1.0
            core.cost[i] += 1.0
            if s.reached[i] and cfg.terminate_on_violation and not already:
                core.stage[i] -= 1  # the drive advanced it: a failed step reaches nothing
                s.goal[i] = False


def patch_ranges(core, ranges: np.ndarray, scale: float = 1.0) -> np.ndarray:
    """``ranges`` (N, n_rays; lidar ranges divided by ``scale``) with each robot's movers seen as well."""
    cfg = core.config
    if not cfg.has_movers or cfg.n_rays == 0:
        return ranges
    from sweeper_env.world import ray_offsets

    offsets = ray_offsets(cfg.n_rays, cfg.lidar_fov)
    for i in range(core.n):
        state = core.mover_states[i]
        if state is None or not state.movers:
            continue
        state.sync(float(core.time[i]))
        a = core.heading[i] + offsets
        hits = state.ranges(float(core.x[i]), float(core.y[i]), np.cos(a), np.sin(a), cfg.lidar_range)
        ranges[i] = np.minimum(ranges[i], hits / scale)
    return ranges


def nearest_movers(core, k: int) -> np.ndarray:
    """The observation part ``movers``: the ``k`` nearest movers of each robot, nearest first, each as presence
    (1), (forward, left) offset / lidar range, (forward, left) velocity / v0 and its size (bounding radius) /
    lidar range, in the robot's frame (HighwayEnv's kinematics convention); rows of zeros pad where a robot has
    fewer (N, 6 k)."""
    out = np.zeros((core.n, MOVER_FEATURES, k))
    rng = core.config.lidar_range
    for i in range(core.n):
        state = core.mover_states[i]
        if state is None or not state.movers:
            continue
        state.sync(float(core.time[i]))
        c = state.centres() - np.array([core.x[i], core.y[i]])
        vel = np.array([tuple(b.velocity) for b in state.bodies], float).reshape(-1, 2)
        order = np.argsort(np.hypot(c[:, 0], c[:, 1]))[:k]
        h = core.heading[i]
        cos_h, sin_h = math.cos(h), math.sin(h)
        for j, m in enumerate(order):
            out[i, :, j] = 1.0, (cos_h * c[m, 0] + sin_h * c[m, 1]) / rng, (-sin_h * c[m, 0] + cos_h * c[m, 1]) / rng, \
                (cos_h * vel[m, 0] + sin_h * vel[m, 1]) / core.v0, (-sin_h * vel[m, 0] + cos_h * vel[m, 1]) / core.v0, \
                state.movers[m].radius / rng
    return out.transpose(0, 2, 1).reshape(core.n, MOVER_FEATURES * k)
