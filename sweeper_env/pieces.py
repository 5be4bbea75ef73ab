"""Motion pieces: a straight line and a circular arc, the shapes both the robot's steps and the planner's
paths are made of (the world checks them, the planner strings them into paths)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sweeper_env import geometry


@dataclass(frozen=True)
class Line:
    start: np.ndarray
    end: np.ndarray

    @property
    def length(self) -> float:
        return float(np.hypot(*(self.end - self.start)))

    @property
    def heading_rad(self) -> float:
        d = self.end - self.start
        return math.atan2(d[1], d[0])

    def start_heading(self) -> float:
        return self.heading_rad

    def end_heading(self) -> float:
        return self.heading_rad

    def point_at(self, s: np.ndarray) -> np.ndarray:
        """Points (N, 2) at arc-length ``s`` (N,) from the start."""
        u = (self.end - self.start) / max(self.length, 1e-300)
        return self.start + np.asarray(s, float)[:, None] * u

    def to_dict(self) -> dict:
        return {"type": "line", "start": as_xy(self.start), "end": as_xy(self.end)}


@dataclass(frozen=True)
class Arc:
    """Arc of ``radius`` about ``center`` from ``start_angle``, turning ``sweep`` radians (+ ccw, - cw)."""

    center: np.ndarray
    radius: float
    start_angle: float
    sweep: float

    @property
    def direction(self) -> int:
        return 1 if self.sweep >= 0 else -1

    @property
    def length(self) -> float:
        return abs(self.sweep) * self.radius

    @property
    def start(self) -> np.ndarray:
        return self.center + self.radius * geometry.unit(self.start_angle)

    @property
    def end(self) -> np.ndarray:
        return self.center + self.radius * geometry.unit(self.start_angle + self.sweep)

    def start_heading(self) -> float:
        return self.start_angle + self.direction * math.pi / 2

    def end_heading(self) -> float:
        return self.start_angle + self.sweep + self.direction * math.pi / 2

    def point_at(self, s: np.ndarray) -> np.ndarray:
        angle = self.start_angle + self.direction * np.asarray(s, float) / self.radius
        return self.center + self.radius * geometry.unit(angle)

    def to_dict(self) -> dict:
        return {
            "type": "arc",
            "center": as_xy(self.center),
            "radius": float(self.radius),
            "start": as_xy(self.start),
            "end": as_xy(self.end),
            "direction": "ccw" if self.direction > 0 else "cw",
        }


Piece = Line | Arc


def as_xy(p: np.ndarray) -> list[float]:
    """A point as the JSON pair [x, y]."""
    return [float(p[0]), float(p[1])]


def angle_difference(a: float, b: float) -> float:
    """Smallest signed difference a - b, in (-pi, pi]."""
    return (a - b + math.pi) % (2 * math.pi) - math.pi


def motion_piece(x: float, y: float, heading: float, curvature: float, length: float):
    """The line or arc a constant curvature draws over ``length`` (None for no motion)."""
    if length <= 0:
        return None
    start = np.array([x, y])
    if curvature == 0.0:
        return Line(start, start + length * np.array([math.cos(heading), math.sin(heading)]))
    r = 1.0 / abs(curvature)
    d = 1.0 if curvature > 0 else -1.0
    center = start + d * r * np.array([-math.sin(heading), math.cos(heading)])
    return Arc(center, r, heading - d * math.pi / 2, d * length / r)


def inside_bounds(piece: Piece, bounds, tol: float = 1e-9) -> bool:
    """Whether a step's line or arc stays in the rectangle (scalar math: this runs every step)."""
    x0, y0, x1, y1 = bounds
    if isinstance(piece, Line):
        pts = [(piece.start[0], piece.start[1]), (piece.end[0], piece.end[1])]
    else:
        cx, cy, r = piece.center[0], piece.center[1], piece.radius
        a0, a1 = piece.start_angle, piece.start_angle + piece.sweep
        pts = [(cx + r * math.cos(a0), cy + r * math.sin(a0)), (cx + r * math.cos(a1), cy + r * math.sin(a1))]
        d = 1.0 if piece.sweep >= 0 else -1.0
        for k, (ex, ey) in enumerate(((r, 0.0), (0.0, r), (-r, 0.0), (0.0, -r))):
            if ((k * math.pi / 2 - piece.start_angle) * d) % (2 * math.pi) <= abs(piece.sweep):
                pts.append((cx + ex, cy + ey))
    return all(x0 - tol <= px <= x1 + tol and y0 - tol <= py <= y1 + tol for px, py in pts)
