"""Minimum-time paths: every turn of a route becomes a chain of tangent arcs that trades radius for speed.

:mod:`sweeper_env.planner.route` gives a route's time in closed form with its gradient; SLSQP minimises it
with every sweep >= 0 and every tangent existing. Clearance to the other obstacles and the walls is then
checked exactly, and only a broken rule becomes a constraint for another round. Routes other than the
shortest path's are tried in order of length while their length / v0 (a lower bound on any path along
them) is below the best time found.
"""

from __future__ import annotations

import math

import numpy as np

from sweeper_env import geometry
from sweeper_env.planner.path import Arc, Line, Path
from sweeper_env.planner.route import MARGIN, TWO_PI, RouteModel, Turn
from sweeper_env.scene import Scene


# -- solving -----------------------------------------------------------------------------------------------


def _solve(chain: RouteModel, x0: np.ndarray, extra: list, scale: np.ndarray, maxiter: int = 300):
    """SLSQP from ``x0`` in scaled variables: minimum time, sweeps >= 0, tangents exist, plus ``extra``."""
    if chain.n_params == 0:  # every turn is fixed (full speed already): nothing to optimise
        return x0

    def fun(y):
        e = chain.evaluate(y * scale)
        return e["time"], e["grad"] * scale

    cons = [{"type": "ineq", "fun": lambda y: chain.evaluate(y * scale)["cons"],
             "jac": lambda y: chain.evaluate(y * scale)["cons_jac"] * scale}]
    for c in extra:
        cons.append({"type": "ineq", "fun": lambda y, c=c: c.value(y * scale),
                     "jac": lambda y, c=c: c.gradient(y * scale) * scale})
    bounds = [(None if lo is None else lo / s, None if hi is None else hi / s) for (lo, hi), s in zip(chain.bounds, scale)]
    from scipy.optimize import minimize  # here: importing scipy.optimize costs an env's cold start 0.6 s

    res = minimize(fun, x0 / scale, jac=True, method="SLSQP", bounds=bounds, constraints=cons,
                   options={"maxiter": maxiter, "ftol": 1e-9})
    return res.x * scale


class _Keep:
    """A violated rule made a constraint: a piece's clearance to one obstacle, or its distance to one wall.

    The value is exact; the gradient follows the envelope theorem: the closest point of the piece moves with
    the variables, the obstacle's closest point and the fraction along the piece are held.
    """

    def __init__(self, chain: RouteModel, tag, target: int):
        self.chain, self.tag, self.target = chain, tag, target
        self.scene = chain.scene
        self.n_obstacles = len(self.scene.obstacles)
        self._memo: tuple | None = None  # (x's bytes, what the rule measured there)

    def _at(self, x):
        """What the rule measures of its piece at ``x``: the closest pair, or the wall slack (once per x: SLSQP
        asks the value and the gradient at the same point)."""
        key = x.tobytes()
        if self._memo is None or self._memo[0] != key:
            piece = next((p for p, tag in self.chain.pieces(x) if tag == self.tag), None)
            if piece is None:
                raise KeyError(self.tag)
            if self.target >= self.n_obstacles:
                measured = _wall_slack(piece, self.scene.bounds, self.target - self.n_obstacles)
            else:
                measured = _closest_pair(piece, self.scene.obstacles[self.target])
            self._memo = (key, measured)
        return self._memo[1]

    def value(self, x: np.ndarray) -> np.ndarray:
        measured = self._at(x)
        if self.target >= self.n_obstacles:
            return np.array([measured[0]])
        return np.array([measured[0] - self.scene.clearance - MARGIN])

    def gradient(self, x: np.ndarray) -> np.ndarray:
        measured = self._at(x)
        if self.target >= self.n_obstacles:
            side = self.target - self.n_obstacles
            _, t = measured
            _, J = self.chain.point_jacobian(x, self.tag, t)
            axis, sign = side % 2, (1.0 if side < 2 else -1.0)  # walls: xmin, ymin (>=), xmax, ymax (<=)
            return (sign * J[axis])[None]
        _, t, near = measured
        p, J = self.chain.point_jacobian(x, self.tag, t)
        n = p - near
        length = math.hypot(*n)
        if length == 0.0:
            return np.zeros((1, self.chain.n_params))
        return ((n / length) @ J)[None]


def _closest_pair(piece, obstacle) -> tuple[float, float, np.ndarray]:
    """(distance, fraction along ``piece``, obstacle point) of the closest pair of a piece and an obstacle.

    Exact by candidates wherever the two do not cross: the closest pair of a line or arc and a segment has
    one end at an end point of either, or (an arc) on the perpendicular from the arc's centre to the
    segment; a disc's is on the line from its centre to the piece's point nearest it.
    """
    cand = []  # (distance, fraction along the piece, obstacle point)
    points = {}

    def at(t):
        if t not in points:
            points[t] = piece.point_at(np.array([t * piece.length]))[0]
        return points[t]

    starts, ends = obstacle.edges()
    if len(starts):
        for t in (0.0, 1.0):  # the piece's end points
            q = obstacle.nearest_point(at(t))
            cand.append((math.hypot(*(at(t) - q)), t, q))
        for v in starts:  # the polygon's corners
            t = _nearest_fraction(piece, v)
            cand.append((math.hypot(*(at(t) - v)), t, v))
        if isinstance(piece, Arc) and piece.length > 0:
            for e0, e1 in zip(starts, ends):
                ab = e1 - e0
                u = float(np.dot(piece.center - e0, ab) / np.dot(ab, ab))
                foot = e0 + u * ab
                along = ((math.atan2(*(foot - piece.center)[::-1]) - piece.start_angle) * piece.direction) % TWO_PI
                if 0.0 <= u <= 1.0 and along <= abs(piece.sweep):
                    t = along / abs(piece.sweep)
                    cand.append((math.hypot(*(at(t) - foot)), t, foot))
    for c, r in zip(*obstacle.discs()):
        t = _nearest_fraction(piece, c)
        v = at(t) - c
        cand.append((math.hypot(*v) - r, t, c + r * v / max(math.hypot(*v), 1e-300)))
    return min(cand, key=lambda item: item[0])


def _nearest_fraction(piece, point: np.ndarray) -> float:
    """Fraction along a line or arc of its point nearest to ``point``."""
    if piece.length == 0:
        return 0.0
    if isinstance(piece, Line):
        ab = piece.end - piece.start
        return float(np.clip(np.dot(point - piece.start, ab) / np.dot(ab, ab), 0.0, 1.0))
    span = abs(piece.sweep)
    along = ((math.atan2(*(point - piece.center)[::-1]) - piece.start_angle) * piece.direction) % TWO_PI
    if along <= span:
        return along / span
    ends = piece.point_at(np.array([0.0, piece.length]))
    return 0.0 if math.hypot(*(ends[0] - point)) <= math.hypot(*(ends[1] - point)) else 1.0


def _wall_slack(piece, bounds, side: int) -> tuple[float, float]:
    """How far inside wall ``side`` (0 xmin, 1 ymin, 2 xmax, 3 ymax) the piece stays, and where (fraction).

    Exact: a line's extremes are its ends; an arc's are its ends or the circle's extreme point toward the
    wall where the arc covers it.
    """
    ts = [0.0, 1.0]
    if isinstance(piece, Arc) and piece.sweep != 0:
        angle = (math.pi, 1.5 * math.pi, 0.0, 0.5 * math.pi)[side]
        along = ((angle - piece.start_angle) * piece.direction) % TWO_PI
        if along <= abs(piece.sweep):
            ts.append(along / abs(piece.sweep))
    pts = piece.point_at(np.array(ts) * piece.length)
    axis = side % 2
    slack = pts[:, axis] - bounds[side] if side < 2 else bounds[side] - pts[:, axis]
    i = int(np.argmin(slack))
    return float(slack[i]), float(ts[i])


def _all_distances(scene: Scene, pieces) -> np.ndarray:
    """Exact distances (n_pieces, n_obstacles) from every piece to every obstacle, in two batched calls."""
    out = np.full((len(pieces), len(scene.obstacles)), np.inf)
    if not scene.obstacles:
        return out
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


def _piece_clearances(scene: Scene, pieces) -> np.ndarray:
    """Distance from each piece to the nearest obstacle: exact below clearance + 1, else at least that."""
    out = np.full(len(pieces), np.inf)
    cutoff = scene.clearance + 1.0
    li = [i for i, p in enumerate(pieces) if isinstance(p, Line)]
    ai = [i for i, p in enumerate(pieces) if isinstance(p, Arc)]
    if li:
        out[li] = geometry.min_clearance_segments(
            scene, np.array([pieces[i].start for i in li]), np.array([pieces[i].end for i in li]), cutoff)
    if ai:
        arcs = [pieces[i] for i in ai]
        out[ai] = geometry.min_clearance_arcs(
            scene, np.array([a.center for a in arcs]), np.array([a.radius for a in arcs]),
            np.array([a.start_angle for a in arcs]), np.array([a.sweep for a in arcs]), cutoff)
    return out


def _pieces_inside(scene: Scene, pieces) -> np.ndarray:
    """Whether each piece stays inside the bounds (exact, vectorised)."""
    ok = np.ones(len(pieces), bool)
    li = [i for i, p in enumerate(pieces) if isinstance(p, Line)]
    ai = [i for i, p in enumerate(pieces) if isinstance(p, Arc)]
    if li:
        ends = np.array([[pieces[i].start, pieces[i].end] for i in li]).reshape(-1, 2)
        ok[li] = scene.inside_bounds(ends).reshape(-1, 2).all(axis=1)
    if ai:
        arcs = [pieces[i] for i in ai]
        ok[ai] = geometry.arc_bounds_ok(np.array([a.center for a in arcs]), np.array([a.radius for a in arcs]),
                                        np.array([a.start_angle for a in arcs]), np.array([a.sweep for a in arcs]),
                                        scene.bounds)
    return ok


def _violations(chain: RouteModel, x: np.ndarray) -> list[tuple[tuple, int]]:
    """(piece tag, obstacle index or n_obstacles + wall side) pairs that break the clearance or the bounds."""
    tagged = chain.pieces(x)
    pieces = [p for p, _ in tagged]
    scene = chain.scene
    out = []
    close = np.flatnonzero(_piece_clearances(scene, pieces) < scene.clearance - 1e-9)
    if len(close):
        d = _all_distances(scene, [pieces[i] for i in close])
        for i, j in zip(*np.nonzero(d < scene.clearance - 1e-9)):
            out.append((tagged[close[i]][1], int(j)))
    for i in np.flatnonzero(~_pieces_inside(scene, pieces)):
        for side in range(4):
            if _wall_slack(pieces[i], scene.bounds, side)[0] < -1e-9:
                out.append((tagged[i][1], len(scene.obstacles) + side))
    return out


class RouteOptimiser:
    """The fastest legal path along one route: single arcs per turn first, then chains refined from them.

    Rules the result breaks (clearance to another obstacle, a wall) become constraints for another round,
    and stay constraints in the refinement.
    """

    def __init__(self, scene: Scene, start, goal, turns: list[Turn], heading: float | None = None, waypoints=()):
        self.scene, self.start, self.goal, self.turns = scene, start, goal, turns
        self.heading, self.waypoints = heading, waypoints
        self.keys: set = set()
        self.chain: RouteModel | None = None
        self.x: np.ndarray | None = None
        self.path: Path | None = None

    @property
    def time(self) -> float:
        return math.inf if self.path is None else self.path.duration(self.scene.max_speed)

    def solve(self, arcs_per_turn: int = 1, rounds: int = 4) -> Path | None:
        """Optimise with ``arcs_per_turn`` arcs per corner, from the last solution if there is one."""
        chain = RouteModel(self.scene, self.start, self.goal, self.turns, self.heading, arcs_per_turn)
        x = chain.first_point(self.chain, self.x)
        if x is None:
            return self.path
        scale = chain.scales(x)
        for _ in range(rounds):
            extra = [_Keep(chain, tag, target) for tag, target in _expand(chain, self.keys)]
            x = _solve(chain, x, extra, scale)
            broken = _violations(chain, x)
            if broken:
                self.keys |= {(chain.turn_of_piece(tag), tag[0], target) for tag, target in broken}
                continue
            path = chain.path(x)
            if path.max_heading_jump() <= 1e-6 and path.max_gap() <= 1e-6 and path.duration(self.scene.max_speed) < self.time:
                self.chain, self.x, self.path = chain, x, path
            break
        return self.path


def optimise_route(scene: Scene, start, goal, turns: list[Turn], heading: float | None = None,
                   arcs_per_turn: int = 3, waypoints=()) -> Path | None:
    """The fastest legal path with the given turns (``arcs_per_turn`` arcs per corner), or None."""
    opt = RouteOptimiser(scene, start, goal, turns, heading, waypoints)
    opt.solve(1)
    if arcs_per_turn > 1 and opt.path is not None:
        opt.solve(arcs_per_turn)
    if opt.path is None or not is_legal(scene, opt.path, heading, waypoints):
        return None
    return opt.path


def _expand(chain: RouteModel, keys) -> list:
    """Constraint keys (turn, piece kind, target) as this chain's piece tags: every arc of a turn."""
    out = []
    for tag_kind, count in (("arc", len(chain.arc_circle)), ("line", len(chain.line_from))):
        for i in range(count):
            tag = (tag_kind, i)
            t = chain.turn_of_piece(tag)
            for kt, kk, target in keys:
                if kt == t and kk == tag_kind:
                    out.append((tag, target))
    return out


def is_legal(scene: Scene, path: Path, start_heading: float | None = None, waypoints=()) -> bool:
    """Exact check of the rules: clearance, bounds, tangent continuity, radii, start heading, waypoints."""
    if not path.pieces:
        return False
    if _piece_clearances(scene, path.pieces).min() < scene.clearance - 1e-9 or not _pieces_inside(scene, path.pieces).all():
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


# -- routes --------------------------------------------------------------------------------------------


def turns_from_path(path: Path, graph, heading: float | None = None, waypoints=(), goal=None) -> list[Turn]:
    """The turns of a tangent-graph path, each labelled by what anchors its circle.

    An arc on a clearance circle is a corner; the first arc of a path with a start heading is the start
    turn; an arc through a waypoint is a waypoint turn; a last arc ending on the goal is an end turn (the
    turn-turn case). A start heading or waypoint the path passes straight gets a turn of zero sweep, so
    the optimiser keeps it.
    """
    rmin = graph.scene.min_turn_radius
    placed: list[tuple[float, Turn]] = []
    waypoints = [np.asarray(w, float) for w in waypoints]
    matched = [False] * len(waypoints)
    n = len(path.pieces)
    for i, piece in enumerate(path.pieces):
        if not isinstance(piece, Arc):
            continue
        d, c, r = float(piece.direction), piece.center, piece.radius
        entry, sweep = piece.start_angle, abs(piece.sweep)
        near = np.flatnonzero((np.hypot(*(graph.centers - c).T) < 1e-9) & (np.abs(graph.radii - r) < 1e-9))
        if i == 0 and heading is not None:
            turn = Turn("start", d, path.start, c, r, entry, sweep)
        elif len(near):
            turn = Turn("corner", d, graph.centers[near[0]], c, r, entry, sweep)
        elif i == n - 1 and goal is not None and np.hypot(*(piece.end - np.asarray(goal, float))) < 1e-9:
            turn = Turn("end", d, np.asarray(goal, float), c, r, entry, sweep)
        else:
            hits = [j for j, w in enumerate(waypoints) if not matched[j]
                    and geometry.point_arc_distance(w, c, r, piece.start_angle, piece.sweep) < 1e-7]
            if not hits:
                raise ValueError(f"arc {i} of the path is on no known circle")
            matched[hits[0]] = True
            turn = Turn("waypoint", d, waypoints[hits[0]], c, r, entry, sweep)
        placed.append((float(i), turn))
    if heading is not None and not (placed and placed[0][1].kind == "start"):
        d = placed[0][1].direction if placed else 1.0
        c = path.start + d * rmin * geometry.unit(heading + math.pi / 2)
        placed.insert(0, (-1.0, Turn("start", d, path.start, c, rmin, math.atan2(*(path.start - c)[::-1]), 0.0)))
    for j, w in enumerate(waypoints):
        if matched[j]:
            continue
        for i, piece in enumerate(path.pieces):
            if isinstance(piece, Line) and geometry.point_segment_distance(w, piece.start, piece.end) < 1e-7:
                c = w + rmin * geometry.unit(piece.heading_rad + math.pi / 2)
                placed.append((i + 0.5, Turn("waypoint", 1.0, w, c, rmin, math.atan2(*(w - c)[::-1]), 0.0)))
                break
        else:
            raise ValueError(f"waypoint {tuple(w)} is not on the path")
    placed.sort(key=lambda item: item[0])
    return [t for _, t in placed]


#: Routes the fastest-path search looks at, at most (in order of length). On the CUMCM scene a query has
#: had at most a handful worth optimising; a scene whose speed law makes turns very slow would make nearly
#: every route a candidate, and the search would not end in a lifetime.
MAX_ROUTES = 16


def fastest_path(graph, start, goal, heading: float | None = None, arcs_per_turn: int = 3) -> Path | None:
    """The minimum-time legal path from ``start`` (with ``heading`` if given) to ``goal``; None if none.

    Routes come in order of their shortest length and each is optimised with single arcs; the search
    stops once a route's length / v0, a lower bound on any path along it, reaches the best time found, or
    after :data:`MAX_ROUTES` routes.
    The best routes are then refined with chains of ``arcs_per_turn`` arcs.
    """
    from sweeper_env.planner.graph import point_terminal, pose_terminal

    scene = graph.scene
    v0 = scene.max_speed
    first = point_terminal(start) if heading is None else pose_terminal(start, heading, scene.min_turn_radius)
    q = graph.query([first], [point_terminal(goal)])  # the episode's shortest path built it already
    best, best_time = None, math.inf
    tried: list[RouteOptimiser] = []
    for k, (length, nodes) in enumerate(q.routes(int(q.start_super[0]), int(q.goal_super[0]), lambda: best_time * v0)):
        if k >= MAX_ROUTES:  # bounded work: a slow speed law (v(3) = 5.6e-4) makes nearly every route a candidate
            import warnings

            warnings.warn(f"fastest path: stopped after {MAX_ROUTES} routes that could still be faster; the answer is "
                          f"the fastest of those (legal, but not proven the fastest of all)", RuntimeWarning, stacklevel=3)
            break
        if length >= best_time * v0:
            continue
        route = q.path_of(nodes)
        time = route.duration(v0)
        if time < best_time:  # the route's own shortest path is legal: the tangent graph checked it
            best, best_time = route, time
        if not route.arcs and heading is None:
            continue  # a straight line: nothing is faster
        opt = RouteOptimiser(scene, start, goal, turns_from_path(route, graph, heading, goal=goal), heading)
        opt.solve(1)
        if opt.path is not None:
            tried.append(opt)
            best_time = min(best_time, opt.time)
    if arcs_per_turn > 1:
        for opt in tried:
            if opt.time <= best_time * (1 + 1e-4):  # chains gain ~1e-5: only near-ties can change places
                opt.solve(arcs_per_turn)
    for opt in sorted(tried, key=lambda o: o.time):
        if opt.time < best.duration(v0) and is_legal(scene, opt.path, heading):
            best = opt.path.merged()
            break
    return best
