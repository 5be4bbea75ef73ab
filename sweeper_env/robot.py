"""The robot model: the rollover speed law and exact unicycle integration of a constant (speed, curvature).

The planner times its paths with :func:`speed_limit` and the environment moves the robot with
:func:`integrate`, so both share one motion model.
"""

from __future__ import annotations

import math

import numpy as np

from sweeper_env.scene.model import DEFAULT_MAX_SPEED

#: Constants of the CUMCM-2012 rollover law v(rho) = v0 / (1 + exp(ROLLOVER_OFFSET - ROLLOVER_GAIN rho^2)).
ROLLOVER_OFFSET = 10.0
ROLLOVER_GAIN = 0.1


def speed_limit(radius: float | np.ndarray, max_speed: float = DEFAULT_MAX_SPEED) -> np.ndarray | float:
    """Fastest legal speed on an arc of ``radius`` (units); ``inf`` radius (a line) gives ``max_speed``."""
    if isinstance(radius, float):  # the environment's per-step call: no array overhead
        if math.isinf(radius):
            return max_speed
        exponent = ROLLOVER_OFFSET - ROLLOVER_GAIN * radius * radius
        return 0.0 if exponent > 700 else max_speed / (1.0 + math.exp(exponent))
    r = np.asarray(radius, dtype=float)
    with np.errstate(over="ignore"):
        v = max_speed / (1.0 + np.exp(ROLLOVER_OFFSET - ROLLOVER_GAIN * np.square(r)))
    v = np.where(np.isinf(r), max_speed, v)
    return float(v) if v.ndim == 0 else v


def seconds_per_unit(radius: np.ndarray, max_speed: float = DEFAULT_MAX_SPEED) -> tuple[np.ndarray, np.ndarray]:
    """Time per unit of arc length at the legal top speed on ``radius``, 1 / v(rho), and its derivative in rho.

    The fastest-path optimiser's objective is sum(rho * theta / v(rho)); this gives it in closed form.
    """
    r = np.asarray(radius, dtype=float)
    with np.errstate(over="ignore"):
        e = np.exp(ROLLOVER_OFFSET - ROLLOVER_GAIN * r * r)
    return (1.0 + e) / max_speed, -2.0 * ROLLOVER_GAIN * r * e / max_speed


def integrate(
    x: float, y: float, heading_rad: float, speed: float, curvature: float, duration: float
) -> tuple[float, float, float]:
    """Pose after driving ``duration`` seconds at constant ``speed`` and ``curvature`` (1/units, + is left).

    Exact: a straight segment for zero curvature, otherwise an arc of radius 1/|curvature|.
    """
    s = speed * duration
    turn = curvature * s
    if abs(turn) < 1e-9:
        # Series form avoids the 0/0 of sin(turn)/curvature on near-straight motion.
        c = 1.0 - turn * turn / 6.0
        d = turn / 2.0 - turn**3 / 24.0
    else:
        c = np.sin(turn) / turn
        d = (1.0 - np.cos(turn)) / turn
    cos_h, sin_h = np.cos(heading_rad), np.sin(heading_rad)
    dx = s * (c * cos_h - d * sin_h)
    dy = s * (c * sin_h + d * cos_h)
    return x + dx, y + dy, heading_rad + turn


def integrate_batch(x, y, heading_rad, speed, curvature, duration) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`integrate` of N robots at once (arrays in, arrays out)."""
    s = speed * duration
    turn = curvature * s
    small = np.abs(turn) < 1e-9
    safe = np.where(small, 1.0, turn)
    c = np.where(small, 1.0 - turn * turn / 6.0, np.sin(turn) / safe)
    d = np.where(small, turn / 2.0 - turn**3 / 24.0, (1.0 - np.cos(turn)) / safe)
    cos_h, sin_h = np.cos(heading_rad), np.sin(heading_rad)
    return x + s * (c * cos_h - d * sin_h), y + s * (c * sin_h + d * cos_h), heading_rad + turn
