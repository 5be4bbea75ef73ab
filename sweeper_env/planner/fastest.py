"""Minimum-time paths: trade turning radius for speed under the rollover law, keeping the clearance.

Starting from a shortest path (its sequence of turns), every turn becomes a chain of tangent arcs whose
centres and radii are free; lines are the tangents between consecutive turns. The total time
sum(line / v0) + sum(rho * angle / v(rho)) is minimised by SLSQP with the exact clearance of every piece
to every nearby obstacle as inequality constraints, and the result is checked exactly before it is used.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from sweeper_env import geometry
from sweeper_env.planner.path import Arc, Line, Path
from sweeper_env.robot import speed_limit
from sweeper_env.scene import Scene

TWO_PI = 2 * math.pi
#: Safety margin (units) the optimiser keeps beyond the clearance, so round-off cannot break it.
MARGIN = 1e-7
#: Obstacles farther than this from a piece of the initial path are left out of its constraints.
NEAR = 60.0


@dataclass
class _Turn:
    kind: str  # "free" (an obstacle corner), "start" (tangent to the start heading), "waypoint" (through a point)
    direction: float
    center: np.ndarray
    radius: float
    entry: float  # angle on the circle where the initial path arrives
    exit: float
    anchor: np.ndarray | None = None
    heading: float | None = None
    n_before: int = 0
    n_after: int = 0


class _Problem:
    def __init__(self, scene: Scene, start, goal, turns: list[_Turn], rmax: float):
        self.scene = scene
        self.start = np.asarray(start, float)
        self.goal = np.asarray(goal, float)
        self.turns = turns
        self.rmin = scene.min_turn_radius
        self.rmax = rmax
        self.v0 = scene.max_speed
        x0, lo, hi = [], [], []
        for t in turns:
            sweep = _sweep(t.entry, t.exit, t.direction)
            if t.kind == "free":
                x0 += [t.center[0], t.center[1], t.radius]
                lo += [t.center[0] - 200, t.center[1] - 200, self.rmin]
                hi += [t.center[0] + 200, t.center[1] + 200, rmax]
            elif t.kind == "start":
                x0 += [t.radius]
                lo += [self.rmin]
                hi += [rmax]
            else:
                phi = math.atan2(*(t.center - t.anchor)[::-1])
                x0 += [phi, t.radius]
                lo += [phi - TWO_PI, self.rmin]
                hi += [phi + TWO_PI, rmax]
            # chained circles split the initial arc evenly; a waypoint stays on the anchor circle
            w = _sweep(t.entry, _angle(t.anchor, t.center), t.direction) if t.kind == "waypoint" else sweep / 2
            for k in range(t.n_before):
                beta = t.entry + t.direction * w * (k + 1) / (t.n_before + 1)
                x0 += [beta, t.radius]
                lo += [beta - TWO_PI, self.rmin]
                hi += [beta + TWO_PI, rmax]
            for k in range(t.n_after):
                beta = t.entry + t.direction * (w + (sweep - w) * (k + 1) / (t.n_after + 1))
                x0 += [beta, t.radius]
                lo += [beta - TWO_PI, self.rmin]
                hi += [beta + TWO_PI, rmax]
        self.x0 = np.array(x0, float)
        self.bounds = list(zip(lo, hi))
        self.ref = None
        self._memo = None
        self.margin = MARGIN
        geo = self.geometry(self.x0)
        if geo is None:
            raise ValueError("initial path is not a valid chain of tangent arcs")
        self.ref = geo["raw_sweeps"]
        pieces = self.pieces(self.x0)
        self.near = self._near_mask(pieces)

    def decode(self, x):
        """Per turn: list of (centre, radius) in travel order, the switch angles, anchor info."""
        out, i = [], 0
        for t in self.turns:
            if t.kind == "free":
                center, radius = np.array([x[i], x[i + 1]]), x[i + 2]
                i += 3
            elif t.kind == "start":
                radius = x[i]
                center = self.start + t.direction * radius * geometry.unit(t.heading + math.pi / 2)
                i += 1
            else:
                radius = x[i + 1]
                center = t.anchor + radius * geometry.unit(x[i])
                i += 2
            before = _chain(center, radius, x[i:i + 2 * t.n_before])
            i += 2 * t.n_before
            after = _chain(center, radius, x[i:i + 2 * t.n_after])
            i += 2 * t.n_after
            # travel order: before-chain (outermost first), anchor, after-chain
            circles = [(c_, r_) for _, c_, r_ in reversed(before)] + [(center, radius)] + [(c_, r_) for _, c_, r_ in after]
            switches = [b for b, _, _ in reversed(before)] + [b for b, _, _ in after]
            out.append((circles, switches, len(before)))
        return out

    def geometry(self, x):
        turns = self.decode(x)
        lines = []
        entries, exits = [], []
        prev_c, prev_r, prev_d = self.start, 0.0, 1.0
        for t, (circles, _, _) in zip(self.turns, turns):
            c, r = circles[0]
            if t.kind == "start":
                entries.append(_angle(self.start, c))
            else:
                p, q, _, ok = _bitangent(prev_c, prev_r, prev_d, c, r, t.direction)
                if not ok:
                    return None
                lines.append((p, q))
                entries.append(_angle(q, c))
            prev_c, prev_r, prev_d = circles[-1][0], circles[-1][1], t.direction
            exits.append(None)
        p, q, _, ok = _bitangent(prev_c, prev_r, prev_d, self.goal, 0.0, 1.0)
        if not ok:
            return None
        lines.append((p, q))
        # exit angles: where each turn's outgoing line leaves its last circle
        line_iter = 0 if self.turns and self.turns[0].kind == "start" else 1
        for j, (circles, _, _) in enumerate(turns):
            exits[j] = _angle(lines[line_iter + j][0], circles[-1][0])
        arcs, raw = [], []
        for t, (circles, switches, n_before), a_in, a_out in zip(self.turns, turns, entries, exits):
            marks = [a_in] + switches + [a_out]
            for k, (c, r) in enumerate(circles):
                raw.append(_sweep(marks[k], marks[k + 1], t.direction))
                arcs.append((c, r, marks[k], t.direction, k == n_before))
            if t.kind == "waypoint":
                c, r = circles[n_before]
                w = _angle(t.anchor, c)
                raw.append(_sweep(marks[n_before], w, t.direction))
                raw.append(_sweep(w, marks[n_before + 1], t.direction))
        return {"lines": lines, "arcs": arcs, "raw_sweeps": np.array(raw)}

    def sweeps(self, geo):
        raw = geo["raw_sweeps"]
        if self.ref is None:
            return raw
        return self.ref + np.mod(raw - self.ref + math.pi, TWO_PI) - math.pi

    def pieces(self, x):
        geo = self.geometry(x)
        if geo is None:
            return None
        sw = self.sweeps(geo)
        out: list = []
        arc_i = 0
        sweep_i = 0
        line_i = 0
        if not (self.turns and self.turns[0].kind == "start"):
            out.append(Line(*geo["lines"][0]))
            line_i = 1
        for t in self.turns:
            m = 1 + t.n_before + t.n_after
            for _ in range(m):
                c, r, a0, d, _ = geo["arcs"][arc_i]
                out.append(Arc(np.asarray(c), float(r), float(a0), float(d * sw[sweep_i])))
                arc_i += 1
                sweep_i += 1
            if t.kind == "waypoint":
                sweep_i += 2
            out.append(Line(*geo["lines"][line_i]))
            line_i += 1
        return out

    def _near_mask(self, pieces):
        return _all_distances(self.scene, pieces) < NEAR

    def evaluate(self, x):
        """(time, constraint values >= 0), memoised on ``x`` since SLSQP asks for both at each point."""
        key = x.tobytes()
        if self._memo is not None and self._memo[0] == key:
            return self._memo[1]
        geo = self.geometry(x)
        if geo is None:
            out = (1e9, -np.ones(self.n_constraints))
        else:
            pieces = self.pieces(x)
            time = 0.0
            for p in pieces:
                if isinstance(p, Line):
                    time += p.length / self.v0
                else:
                    time += p.radius * abs(p.sweep) / float(speed_limit(p.radius, self.v0))
            x0, y0, x1, y1 = self.scene.bounds
            ext = np.array([np.r_[_extent(p)] for p in pieces])  # (P, 4): xmin, ymin, xmax, ymax
            walls = np.stack([ext[:, 0] - x0, ext[:, 1] - y0, x1 - ext[:, 2], y1 - ext[:, 3]], axis=1)
            clear = _all_distances(self.scene, pieces)[self.near] - (self.scene.clearance + self.margin)
            out = (time, np.concatenate([self.sweeps(geo), clear, walls.ravel()]))
        self._memo = (key, out)
        return out

    def objective(self, x):
        return self.evaluate(x)[0]

    def constraints(self, x):
        return self.evaluate(x)[1]

    def solve(self, maxiter: int = 200, attempts: int = 3) -> Path | None:
        """Optimise from ``x0``; if SLSQP stops slightly infeasible, widen the margin and go on from there."""
        self._memo = None
        self.margin = MARGIN
        self.n_constraints = len(self.constraints(self.x0))
        x = self.x0
        for _ in range(attempts):
            res = minimize(
                self.objective, x, method="SLSQP", bounds=self.bounds,
                constraints=[{"type": "ineq", "fun": self.constraints}],
                options={"maxiter": maxiter, "ftol": 1e-10},
            )
            x = res.x
            pieces = self.pieces(x)
            if pieces is None:
                return None
            path = Path.of(pieces, min_length=1e-12)
            violation = self.scene.clearance - path.clearance(self.scene)
            if violation <= 0 and is_legal(self.scene, path):
                return path
            self.margin = max(self.margin, 0.0) + 10 * max(violation, 1e-7)
            self._memo = None
        return None


def _chain(center, radius, params) -> list:
    """Circles chained from (centre, radius), each internally tangent to the previous one.

    ``params`` holds (switch angle, radius) pairs; returns [(switch angle, centre, radius)], nearest first.
    """
    out, c, r = [], center, radius
    for beta, rho in zip(params[0::2], params[1::2]):
        c = c + (r - rho) * geometry.unit(beta)
        r = rho
        out.append((beta, c, r))
    return out


def _bitangent(c1, r1, d1, c2, r2, d2):
    """Scalar :func:`geometry.bitangents` (the optimiser calls it thousands of times)."""
    dx, dy = c2[0] - c1[0], c2[1] - c1[1]
    dist = math.hypot(dx, dy)
    if dist <= 0:
        return None, None, None, False
    a = (d2 * r2 - d1 * r1) / dist
    if abs(a) > 1.0:
        return None, None, None, False
    b = math.sqrt(1.0 - a * a)
    ex, ey = dx / dist, dy / dist
    nx, ny = a * ex - b * ey, a * ey + b * ex
    t1 = np.array([c1[0] - d1 * r1 * nx, c1[1] - d1 * r1 * ny])
    t2 = np.array([c2[0] - d2 * r2 * nx, c2[1] - d2 * r2 * ny])
    return t1, t2, (ny, -nx), b * dist > 1e-12


def _angle(p, c) -> float:
    return math.atan2(p[1] - c[1], p[0] - c[0])


def _sweep(a, b, d) -> float:
    return float(np.mod((b - a) * d, TWO_PI))


def _all_distances(scene: Scene, pieces) -> np.ndarray:
    """Exact distances (n_pieces, n_obstacles) from every piece to every obstacle, in two batched calls."""
    out = np.empty((len(pieces), len(scene.obstacles)))
    li = [i for i, p in enumerate(pieces) if isinstance(p, Line)]
    ai = [i for i, p in enumerate(pieces) if not isinstance(p, Line)]
    if li:
        out[li] = geometry.segments_to_obstacles(
            scene, np.array([pieces[i].start for i in li]), np.array([pieces[i].end for i in li])
        )
    if ai:
        arcs = [pieces[i] for i in ai]
        out[ai] = geometry.arcs_to_obstacles(
            scene, np.array([a.center for a in arcs]), np.array([a.radius for a in arcs]),
            np.array([a.start_angle for a in arcs]), np.array([a.sweep for a in arcs]),
        )
    return out


def _extent(p):
    if isinstance(p, Line):
        return np.minimum(p.start, p.end), np.maximum(p.start, p.end)
    pts = [p.start, p.end]
    for ang in (0.0, math.pi / 2, math.pi, 1.5 * math.pi):
        if np.mod((ang - p.start_angle) * p.direction, TWO_PI) <= abs(p.sweep):
            pts.append(p.center + p.radius * geometry.unit(ang))
    pts = np.array(pts)
    return pts.min(axis=0), pts.max(axis=0)


def turns_from_path(path: Path, start_heading: float | None, waypoints=()) -> list[_Turn]:
    """The turns of a planner path: each arc, labelled by what anchors its circle."""
    turns = []
    waypoints = [np.asarray(w, float) for w in waypoints]
    for i, a in enumerate(path.arcs):
        entry, exit_ = a.start_angle, a.start_angle + a.sweep
        kind, anchor, heading = "free", None, None
        if i == 0 and start_heading is not None and path.pieces[0] is a:
            kind, anchor, heading = "start", path.start, start_heading
        else:
            for w in waypoints:
                if abs(np.hypot(*(w - a.center)) - a.radius) < 1e-6 and geometry.point_arc_distance(
                    w, a.center, a.radius, a.start_angle, a.sweep
                ) < 1e-6:
                    kind, anchor = "waypoint", w
                    break
        turns.append(_Turn(kind, float(a.direction), np.asarray(a.center, float), a.radius, entry, exit_, anchor, heading))
    if start_heading is not None and (not turns or turns[0].kind != "start"):
        # the path leaves straight along the heading: a start circle with no sweep
        d = 1.0
        r = path.arcs[0].radius if path.arcs else 10.0
        center = path.start + d * r * geometry.unit(start_heading + math.pi / 2)
        ang = _angle(path.start, center)
        turns.insert(0, _Turn("start", d, center, r, ang, ang, path.start, start_heading))
    return turns


def fastest_from_shortest(
    scene: Scene,
    shortest: Path,
    start_heading: float | None = None,
    waypoints=(),
    chains=((0, 0), (1, 1)),
    rmax: float = 400.0,
    maxiter: int = 200,
) -> Path:
    """The fastest path found near ``shortest``'s route; the shortest itself if nothing beats it legally.

    ``chains`` lists (arcs before, arcs after) each turn's anchor circle; each stage starts from the best
    path so far, so chains of three arcs refine the single-arc optimum.
    """
    best, best_time = shortest, shortest.duration(scene.max_speed)
    for n_before, n_after in chains:
        turns = []
        for t in turns_from_path(best, start_heading, waypoints):
            big = _sweep(t.entry, t.exit, t.direction) > 0.05
            nb = n_before if (big and t.kind != "start") else 0
            na = n_after if big else 0
            turns.append(_Turn(**{**t.__dict__, "n_before": nb, "n_after": na}))
        try:
            problem = _Problem(scene, shortest.start, shortest.end, turns, rmax)
        except ValueError:
            continue
        path = problem.solve(maxiter)
        if path is None or not is_legal(scene, path, start_heading, waypoints):
            continue
        time = path.duration(scene.max_speed)
        if time < best_time - 1e-9:
            best, best_time = path.merged(), time
    return best


def is_legal(scene: Scene, path: Path, start_heading: float | None = None, waypoints=()) -> bool:
    """Exact check of the rules: clearance, bounds, tangent continuity, radii, start heading, waypoints."""
    if path.clearance(scene) < scene.clearance - 1e-9 or not path.inside_bounds(scene):
        return False
    if path.max_heading_jump() > 1e-6 or path.max_gap() > 1e-6:
        return False
    if any(a.radius < scene.min_turn_radius - 1e-9 for a in path.arcs):
        return False
    if start_heading is not None and abs(math.remainder(path.start_heading - start_heading, TWO_PI)) > 1e-6:
        return False
    for w in waypoints:
        if _path_distance(path, np.asarray(w, float)) > 1e-6:
            return False
    return True


def _path_distance(path: Path, p: np.ndarray) -> float:
    best = math.inf
    for piece in path.pieces:
        if isinstance(piece, Line):
            d = geometry.point_segment_distance(p, piece.start, piece.end)
        else:
            d = geometry.point_arc_distance(p, piece.center, piece.radius, piece.start_angle, piece.sweep)
        best = min(best, float(d))
    return best
