"""A path as data: a sequence of line and arc pieces, with length, legal duration, clearance and sampling."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np

from sweeper_env import geometry
from sweeper_env.pieces import Arc, Line, Piece, angle_difference, as_xy
from sweeper_env.robot import speed_limit
from sweeper_env.scene import Scene


@dataclass(frozen=True)
class Path:
    """A forward path made of :class:`Line` and :class:`Arc` pieces, in driving order."""

    pieces: tuple[Piece, ...]

    @classmethod
    def of(cls, pieces: Iterable[Piece], min_length: float = 1e-12) -> "Path":
        """A path from ``pieces``, dropping those shorter than ``min_length``."""
        return cls(tuple(p for p in pieces if p.length > min_length))

    @property
    def length(self) -> float:
        return float(sum(p.length for p in self.pieces))

    @property
    def start(self) -> np.ndarray:
        return self.pieces[0].start

    @property
    def end(self) -> np.ndarray:
        return self.pieces[-1].end

    @property
    def start_heading(self) -> float:
        return self.pieces[0].start_heading()

    @property
    def arcs(self) -> list[Arc]:
        return [p for p in self.pieces if isinstance(p, Arc)]

    def duration(self, max_speed: float) -> float:
        """Seconds to drive the path at the fastest legal speed on every piece."""
        return float(sum(piece_duration(p, max_speed) for p in self.pieces))

    def clearance(self, scene: Scene) -> float:
        """Exact minimum distance from the path to any obstacle."""
        lines = [p for p in self.pieces if isinstance(p, Line)]
        arcs = self.arcs
        best = math.inf
        if lines and scene.obstacles:
            d = geometry.segments_to_obstacles(scene, np.array([p.start for p in lines]), np.array([p.end for p in lines]))
            best = min(best, float(d.min()))
        if arcs and scene.obstacles:
            d = geometry.arcs_to_obstacles(
                scene,
                np.array([a.center for a in arcs]),
                np.array([a.radius for a in arcs]),
                np.array([a.start_angle for a in arcs]),
                np.array([a.sweep for a in arcs]),
            )
            best = min(best, float(d.min()))
        return best

    def inside_bounds(self, scene: Scene, tol: float = 1e-9) -> bool:
        lines = [p for p in self.pieces if isinstance(p, Line)]
        ok = all(scene.inside_bounds(np.array([p.start, p.end]), tol).all() for p in lines)
        for a in self.arcs:
            ok &= bool(geometry.arc_bounds_ok(a.center, a.radius, a.start_angle, a.sweep, scene.bounds, tol))
        return ok

    def max_heading_jump(self) -> float:
        """Largest heading change (radians) between consecutive pieces; 0 for a tangent-continuous path."""
        jumps = [abs(angle_difference(b.start_heading(), a.end_heading())) for a, b in zip(self.pieces, self.pieces[1:])]
        return max(jumps, default=0.0)

    def max_gap(self) -> float:
        """Largest distance between the end of one piece and the start of the next."""
        gaps = [float(np.hypot(*(b.start - a.end))) for a, b in zip(self.pieces, self.pieces[1:])]
        return max(gaps, default=0.0)

    def sample(self, spacing: float = 1.0) -> np.ndarray:
        """Points (N, 2) along the path, at most ``spacing`` apart, including both ends."""
        out = [self.pieces[0].start[None]]
        for p in self.pieces:
            n = max(1, int(math.ceil(p.length / spacing)))
            out.append(p.point_at(np.linspace(0.0, p.length, n + 1)[1:]))
        return np.concatenate(out)

    def arc_table(self) -> list[dict]:
        """The table a paper prints: each arc's start, centre, end, radius and direction."""
        return [
            {"start": as_xy(a.start), "center": as_xy(a.center), "end": as_xy(a.end), "radius": float(a.radius),
             "direction": "ccw" if a.direction > 0 else "cw"}
            for a in self.arcs
        ]

    def to_dicts(self) -> list[dict]:
        return [p.to_dict() for p in self.pieces]

    @classmethod
    def from_dicts(cls, pieces: list[dict]) -> "Path":
        """The inverse of :meth:`to_dicts` (the command line's JSON pieces)."""
        out: list[Piece] = []
        for p in pieces:
            if p["type"] == "line":
                out.append(Line(np.array(p["start"], float), np.array(p["end"], float)))
            else:
                c = np.array(p["center"], float)
                a0 = math.atan2(p["start"][1] - c[1], p["start"][0] - c[0])
                a1 = math.atan2(p["end"][1] - c[1], p["end"][0] - c[0])
                d = 1.0 if p["direction"] == "ccw" else -1.0
                out.append(Arc(c, float(p["radius"]), a0, d * (((a1 - a0) * d) % (2 * math.pi))))
        return cls(tuple(out))

    def merged(self, tol: float = 1e-9) -> "Path":
        """The same path with consecutive arcs on one circle, and consecutive collinear lines, joined."""
        out: list[Piece] = []
        for p in self.pieces:
            prev = out[-1] if out else None
            if (
                isinstance(p, Arc) and isinstance(prev, Arc) and prev.direction == p.direction
                and abs(prev.radius - p.radius) < tol and np.allclose(prev.center, p.center, atol=tol)
            ):
                out[-1] = Arc(prev.center, prev.radius, prev.start_angle, prev.sweep + p.sweep)
            elif (
                isinstance(p, Line) and isinstance(prev, Line)
                and abs(angle_difference(p.heading_rad, prev.heading_rad)) < 1e-9
            ):
                out[-1] = Line(prev.start, p.end)
            else:
                out.append(p)
        return Path(tuple(out))


def piece_duration(piece: Piece, max_speed: float) -> float:
    if isinstance(piece, Line):
        return piece.length / max_speed
    return piece.length / float(speed_limit(piece.radius, max_speed))


def concatenate(paths: Sequence[Path]) -> Path:
    pieces: list[Piece] = []
    for p in paths:
        pieces.extend(p.pieces)
    return Path(tuple(pieces))
