"""The drive phase of a step, for N robots at once: action -> command -> motion -> new state.

:func:`drive` decodes the actions (clipped to [-1, 1]; a curvature action below :data:`STRAIGHT` is
straight), applies the rollover limit v(rho) (or clamps to it with the limiter), drives each robot's period
exactly, stopping where its next target comes within the goal tolerance, measures the swept clearance and
the bounds, and books the new pose, time, distance, clearance, cost and stage into the core's arrays.

Two implementations, one arithmetic: :func:`drive_numpy` over arrays (the reference, and the fallback
without numba) and the compiled loop :func:`sweeper_env.kernels.step.drive` (``sweeper-env[fast]``), which
``tests/test_core.py`` holds equal to it.
"""

from __future__ import annotations

import math

import numpy as np

from sweeper_env import geometry
from sweeper_env.kernels import step as ks
from sweeper_env.robot import ROLLOVER_GAIN, ROLLOVER_OFFSET, integrate_batch, speed_limit

#: A curvature action smaller than this is straight: radii beyond 10 / STRAIGHT = 1e7 would only be float
#: noise (a policy's 1e-15), and distances to an arc of radius 1e14 cannot be computed to the clearance.
STRAIGHT = 1e-6
#: Float noise allowed where a quantity meets its limit: a speed at exactly v(rho), a clearance of exactly
#: the limit and a time of exactly the time limit are all within the rules.
TOL = 1e-9


def drive(core, actions: np.ndarray, live: np.ndarray):
    """Drive every live robot of ``core`` with ``actions`` (N, 2, finite floats); returns the Step so far
    (command, motion, goal) and updates the core's state arrays. Robots not live are left as they are."""
    if core.compiled:
        return drive_compiled(core, actions, live)
    return drive_numpy(core, actions, live)


def decode(actions: np.ndarray, v0: float, k_max: float, limiter: bool):
    """(speed, curvature, rollover limit, limited, rollover) of N actions."""
    a = np.clip(actions, -1.0, 1.0)
    a[np.abs(a[:, 1]) < STRAIGHT, 1] = 0.0
    speed = (a[:, 0] + 1.0) * 0.5 * v0
    curvature = a[:, 1] * k_max
    with np.errstate(divide="ignore"):
        limit = np.where(curvature != 0.0, speed_limit(1.0 / np.abs(curvature), v0), v0)
    rollover = speed > limit * (1.0 + TOL)
    limited = rollover & limiter
    return np.where(limited, limit, speed), curvature, limit, limited, rollover & ~limited


def drive_numpy(core, actions: np.ndarray, live: np.ndarray):
    from sweeper_env.env.core import Step

    cfg = core.config
    speed, curvature, limit, limited, rollover = decode(actions, core.v0, core.k_max, cfg.speed_limiter)
    length = speed * core.dt
    start = np.stack([core.x, core.y], axis=1)
    reach = geometry.first_within_batch(start, core.heading, curvature, length, core.aimed, cfg.goal_tolerance)
    reached = np.isfinite(reach)
    moved = np.where(reached, reach, length)
    clearance = core.world.motion_clearances(start, core.heading, curvature, moved)
    moving = speed > 0
    elapsed = np.where(moving, moved / np.where(moving, speed, 1.0), core.dt)
    ex, ey, eh = integrate_batch(core.x, core.y, core.heading, speed, curvature, elapsed)
    ex, ey, eh = np.where(moving, ex, core.x), np.where(moving, ey, core.y), np.where(moving, eh, core.heading)
    collision = clearance < cfg.clearance_limit - TOL
    out = (moved > 0) & ~inside_bounds(start, core.heading, curvature, moved, core.scene.bounds)
    violation = collision | rollover | out
    cost = collision.astype(float) + rollover + out
    m = live
    core.steps[m] += 1
    core.x[m], core.y[m], core.heading[m] = ex[m], ey[m], eh[m]
    core.speed[m], core.curvature[m] = speed[m], curvature[m]
    core.time[m] += elapsed[m]
    core.distance[m] += moved[m]
    core.here[m] = core.world.clearances(np.stack([ex[m], ey[m]], axis=1))
    core.min_clearance[m] = np.minimum(np.minimum(core.min_clearance[m], core.here[m]), clearance[m])
    core.cost[m] += cost[m]
    advance = m & reached & ~(violation & cfg.terminate_on_violation)
    core.stage[advance] += 1
    goal = m & (core.stage == core.n_targets)
    return Step(live, speed, curvature, limit, limited, rollover, moved, elapsed, clearance, reached, collision, out,
                cost, goal, core.aimed)


def drive_compiled(core, actions: np.ndarray, live: np.ndarray):
    """:func:`drive_numpy` as one compiled loop over the robots (:func:`sweeper_env.kernels.step.drive`)."""
    from sweeper_env.env.core import Step  # the core's module imports this one

    n = core.n
    f, b = np.empty((ks.N_OUT_F, n)), np.empty((ks.N_OUT_B, n), np.bool_)
    ks.drive(actions, live, core.state_f, core.state_i, core.aimed, core.n_targets, core.params,
             *core.world.geometry.kernel_arrays, f, b)
    return Step(live, f[ks.O_SPEED], f[ks.O_CURVATURE], f[ks.O_LIMIT], b[ks.B_LIMITED], b[ks.B_ROLLOVER],
                f[ks.O_MOVED], f[ks.O_ELAPSED], f[ks.O_CLEARANCE], b[ks.B_REACHED], b[ks.B_COLLISION], b[ks.B_OUT],
                f[ks.O_COST], b[ks.B_GOAL], core.aimed, out_f=f, out_b=b)


def params(config, world) -> np.ndarray:
    """The constants the compiled drive reads, in one array (see :mod:`sweeper_env.kernels.step`)."""
    x0, y0, x1, y1 = config.scene.bounds
    return np.array([config.v0, config.k_max, config.dt, float(config.speed_limiter), config.goal_tolerance,
                     config.clearance_limit, config.scene.clearance + world.near, float(config.terminate_on_violation),
                     x0, y0, x1, y1, ROLLOVER_OFFSET, ROLLOVER_GAIN, STRAIGHT, TOL, float(config.near_penalty != 0.0),
                     config.near_margin, config.step_cap, config.diagonal, config.lidar_range], np.float64)


def inside_bounds(start: np.ndarray, heading: np.ndarray, curvature: np.ndarray, length: np.ndarray, bounds) -> np.ndarray:
    """Whether each of N constant-curvature motions stays in the rectangle ``bounds`` (to 1e-9)."""
    x0, y0, x1, y1 = bounds
    tol = TOL

    def inside(px, py):
        return (x0 - tol <= px) & (px <= x1 + tol) & (y0 - tol <= py) & (py <= y1 + tol)

    ok = inside(start[:, 0], start[:, 1])
    line = curvature == 0.0
    cos_h, sin_h = np.cos(heading), np.sin(heading)
    ok &= ~line | inside(start[:, 0] + length * cos_h, start[:, 1] + length * sin_h)
    # straight motions give infinite radii (and NaN centres) below; np.where takes their rows from ``ok``
    with np.errstate(divide="ignore", invalid="ignore"):
        r = 1.0 / np.abs(curvature)
        d = np.where(curvature > 0, 1.0, -1.0)
        cx, cy = start[:, 0] + d * r * -sin_h, start[:, 1] + d * r * cos_h
        a0 = heading - d * math.pi / 2
        sweep = d * length / np.where(line, 1.0, r)
        a1 = a0 + sweep
        arc_ok = inside(cx + r * np.cos(a0), cy + r * np.sin(a0)) & inside(cx + r * np.cos(a1), cy + r * np.sin(a1))
        for k, (ex, ey) in enumerate(((1, 0), (0, 1), (-1, 0), (0, -1))):
            covered = ((k * math.pi / 2 - a0) * d) % (2 * math.pi) <= np.abs(sweep)
            arc_ok &= ~covered | inside(cx + ex * r, cy + ey * r)
    return np.where(line, ok, arc_ok)
