"""The baseline among moving obstacles: path-velocity decomposition along the fastest static routes.

The path is fixed first: each of the ``k`` fastest static routes (the exact fastest path, then the shortest
routes of the tangent graph after it, each optimised with single arcs), which keep the clearance from every
static obstacle. Along a path, :func:`speed_profile` finds the earliest arrival of a speed profile that is
constant over each control period (what the env's piecewise-constant controls realise), between 0 (waiting
is allowed) and the slowest rollover limit of the stretch the period drives, and that keeps ``clearance``
from every mover at every instant (the certified distance of :func:`sweeper_env.scene.movers.min_distance`).
The search is A* over (period, arc length), the arc length binned to :data:`BIN` units, with the speed at
each period one of :data:`SPEED_FRACTIONS` of the stretch's limit and the admissible estimate "the rest at
each piece's limit"; a transition is checked against the movers (certified) when the search takes it
(lazily). A route whose search passes :data:`MAX_EXPANSIONS` states is given up: a mover that patrols the
path itself, which a forward-only robot cannot pass, makes that search visit every state it can reach
before it knows. The baseline is the best arrival
over the routes; where none admits a profile within the time limit it is None (``info["baseline_time"]`` is
NaN).

It is exact on its own terms: every plan it returns is re-checked by :func:`check_plan` (and, in the tests,
by dense sampling) against the movers and the static obstacles.
"""

from __future__ import annotations

import heapq
import math
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from sweeper_env.pieces import Arc
from sweeper_env.planner.path import Path
from sweeper_env.robot import speed_limit
from sweeper_env.scene.movers import Mover, min_distance

#: The speeds a period may take, as fractions of the slowest limit of the stretch it drives.
SPEED_FRACTIONS = (1.0, 0.5, 0.0)
#: Arc length bin of the search (units): two states in one bin at one period are one.
BIN = 1.0
#: The search along one route gives up after this many expansions (the route then has no profile).
MAX_EXPANSIONS = 4_000


@dataclass(frozen=True)
class PathTable:
    """A path's pieces by arc length: their starts, limits and a vectorised point look-up."""

    path: Path
    v0: float

    def __post_init__(self):
        pieces = self.path.pieces
        lengths = np.array([p.length for p in pieces])
        object.__setattr__(self, "starts", np.concatenate([[0.0], np.cumsum(lengths)]))
        limits = [speed_limit(p.radius, self.v0) if isinstance(p, Arc) and p.length > 1e-6 else self.v0 for p in pieces]
        object.__setattr__(self, "limits", np.array(limits, float))
        radii = [p.radius for p in pieces if isinstance(p, Arc) and p.length > 1e-6]
        object.__setattr__(self, "k_max", 1.0 / min(radii) if radii else 0.0)
        # the time to drive the rest of the path from each piece's start at its limits (the search's estimate)
        rest = np.concatenate([np.cumsum((lengths / self.limits)[::-1])[::-1], [0.0]])
        object.__setattr__(self, "rest_time", rest)

    def time_to_go(self, s: float) -> float:
        """The least time from arc length ``s`` to the path's end (every piece at its rollover limit): a lower
        bound on any profile, so the A* estimate."""
        j = min(max(0, int(np.searchsorted(self.starts, s, side="right")) - 1), len(self.limits) - 1)
        return float(self.rest_time[j + 1] + max(0.0, self.starts[j + 1] - s) / self.limits[j])

    @property
    def length(self) -> float:
        return float(self.starts[-1])

    def points(self, s) -> np.ndarray:
        """Points (T, 2) at arc lengths ``s`` (T,), clipped to the path."""
        s = np.clip(np.asarray(s, float), 0.0, self.length)
        k = np.clip(np.searchsorted(self.starts, s, side="right") - 1, 0, len(self.path.pieces) - 1)
        out = np.empty((len(s), 2))
        for j in np.unique(k):
            sel = k == j
            out[sel] = self.path.pieces[j].point_at(s[sel] - self.starts[j])
        return out

    def limit_over(self, s0: float, s1: float) -> float:
        """The slowest rollover limit over the stretch [s0, s1]."""
        a = max(0, int(np.searchsorted(self.starts, s0, side="right")) - 1)
        b = max(a, int(np.searchsorted(self.starts, s1, side="left")) - 1)
        return float(self.limits[a:b + 1].min())

    def fastest_speed(self, s: float, dt: float) -> float:
        """The fastest constant speed for one period from ``s``: at most the slowest limit of what it drives."""
        v = self.v0
        for _ in range(4):  # the stretch shrinks as v does, so the limit over it can only rise: 4 rounds settle it
            v_new = self.limit_over(s, min(self.length, s + v * dt))
            if v_new >= v:
                break
            v = v_new
        return v


@dataclass(frozen=True)
class Plan:
    """A baseline plan: the path, the start time, the period, and the speed of each period (the last one is
    driven only until the path ends, at ``arrival``)."""

    path: Path
    t0: float
    dt: float
    speeds: tuple[float, ...]
    arrival: float
    route: int = 0

    @property
    def time(self) -> float:
        """The plan's duration."""
        return self.arrival - self.t0

    def s_at(self, t) -> np.ndarray:
        """Arc length along the path at time(s) ``t``."""
        t = np.atleast_1d(np.asarray(t, float)) - self.t0
        v = np.array(self.speeds + (0.0,))
        starts = np.concatenate([[0.0], np.cumsum(v[:-1] * self.dt)])
        k = np.clip((t // self.dt).astype(int), 0, len(self.speeds))
        s = starts[k] + v[k] * (t - k * self.dt)
        return np.clip(s, 0.0, self.path.length)


def _clear(movers, table: PathTable, s: float, v: float, t: float, duration: float, clearance: float) -> bool:
    """Whether driving the path from ``s`` at ``v`` over [t, t + duration] keeps ``clearance`` from every mover
    (certified: :func:`sweeper_env.scene.movers.min_distance`)."""
    if duration <= 0:
        return True

    def point_at(times):
        return table.points(s + v * (np.asarray(times, float) - t))

    mid = t + duration / 2
    pm = point_at(np.array([mid]))[0]
    for m in movers:
        if float(m.distance(pm - m.position(mid))) - (v + m.speed) * duration / 2 >= clearance:
            continue  # far: nothing closes the gap within the period
        d, _ = min_distance(m, point_at, t, t + duration, v, v * v * table.k_max, cutoff=clearance, stop_below=clearance)
        if d < clearance:
            return False
    return True


def speed_profile(path: Path, movers, t0: float, dt: float, v0: float, clearance: float,
                  deadline: float = math.inf) -> Plan | None:
    """The earliest-arrival speed profile along ``path`` from time ``t0`` avoiding ``movers`` (see the module
    docstring); None where none arrives by ``deadline`` (or the search gives up)."""
    table = PathTable(path, v0)
    S = table.length
    if S <= 1e-9:
        return Plan(path, t0, dt, (), t0)
    # (priority, tie, period, s, parent id, speed, arrival or None)
    nodes: list[tuple] = []  # id -> (k, s, parent, speed)
    heap = [(t0 + table.time_to_go(0.0), 0, 0, 0.0, -1, 0.0, None)]
    closed: set = set()
    tie = 1
    expansions = 0
    while heap:
        prio, _, k, s, parent, v, arrival = heapq.heappop(heap)
        if parent >= 0:  # check the transition that led here (lazily: only the ones the search takes)
            pk, ps = nodes[parent][0], nodes[parent][1]
            t = t0 + pk * dt
            duration = dt if arrival is None else arrival - t
            if not _clear(movers, table, ps, v, t, duration, clearance):
                continue
        if arrival is not None:
            speeds = [v]
            p = parent
            while p > 0:
                speeds.append(nodes[p][3])
                p = nodes[p][2]
            plan = Plan(path, t0, dt, tuple(reversed(speeds)), arrival)
            return plan
        key = (k, int(round(s / BIN)))
        if key in closed:
            continue
        closed.add(key)
        nodes.append((k, s, parent, v))
        me = len(nodes) - 1
        expansions += 1
        if expansions > MAX_EXPANSIONS:
            return None
        t = t0 + k * dt
        vmax = table.fastest_speed(s, dt)
        for f in SPEED_FRACTIONS:
            w = vmax * f
            if w * dt >= S - s - 1e-12 and w > 0:
                arr = t + (S - s) / w
                if arr <= deadline:
                    heapq.heappush(heap, (arr, tie, k + 1, S, me, w, arr))
                    tie += 1
                continue
            ns = s + w * dt
            t_next = t + dt
            estimate = t_next + table.time_to_go(ns)
            if estimate > deadline:
                continue
            heapq.heappush(heap, (estimate, tie, k + 1, ns, me, w, None))
            tie += 1
    return None


def check_plan(plan: Plan, movers, clearance: float, tol: float = 1e-6) -> float:
    """The plan's smallest distance to any mover, over its whole duration, measured afresh period by period
    (certified to ``tol``)."""
    table = PathTable(plan.path, 5.0)
    best = math.inf
    s = 0.0
    for k, v in enumerate(plan.speeds):
        t = plan.t0 + k * plan.dt
        duration = min(plan.dt, plan.arrival - t)

        def point_at(times, s=s, v=v, t=t):
            return table.points(s + v * (np.asarray(times, float) - t))

        for m in movers:
            d, _ = min_distance(m, point_at, t, t + duration, v, v * v * table.k_max, tol=tol)
            best = min(best, d)
        s += v * duration
    return best


def static_routes(scene, points, heading: float | None, k: int = 3) -> list[Path]:
    """The fastest static paths of up to ``k`` routes from ``points[0]`` (with ``heading``) to ``points[-1]``,
    fastest first: the exact fastest path, then the other shortest routes of the tangent graph, each optimised
    with single arcs (a tour has its one fastest tour)."""
    from sweeper_env.planner import planner_for
    from sweeper_env.planner.fastest import RouteOptimiser, is_legal, turns_from_path
    from sweeper_env.planner.graph import GraphQuery, point_terminal, pose_terminal

    planner = planner_for(scene)
    if len(points) > 2:
        return [planner.fastest_tour(points, heading)]
    best = planner.fastest(points[0], points[-1], heading)
    if k <= 1:
        return [best]
    start, goal = np.asarray(points[0], float), np.asarray(points[-1], float)
    graph = planner.graph
    v0 = scene.max_speed
    first = point_terminal(start) if heading is None else pose_terminal(start, heading, scene.min_turn_radius)
    q = GraphQuery(graph, [first], [point_terminal(goal)])
    out = [best]
    for j, (_, nodes) in enumerate(q.routes(int(q.start_super[0]), int(q.goal_super[0]), lambda: math.inf)):
        if j >= 2 * k or len(out) >= k:
            break
        route = q.path_of(nodes)
        path = route
        if route.arcs or heading is not None:
            opt = RouteOptimiser(scene, start, goal, turns_from_path(route, graph, heading, goal=goal), heading)
            opt.solve(1)
            if opt.path is not None and opt.time < route.duration(v0) and is_legal(scene, opt.path, heading):
                path = opt.path.merged()
        if all(_distinct(path, other) for other in out):
            out.append(path)
    return sorted(out, key=lambda p: p.duration(v0))


def _distinct(a: Path, b: Path, gap: float = 2.0) -> bool:
    """Whether two paths take different ways (some point of one is farther than ``gap`` from the other)."""
    pa, pb = a.sample(2.0), b.sample(2.0)
    d = np.hypot(pa[:, None, 0] - pb[None, :, 0], pa[:, None, 1] - pb[None, :, 1])
    return bool(d.min(axis=1).max() > gap or d.min(axis=0).max() > gap)


#: Baselines this process has computed, by query (an evaluation of several agents on one suite plans each
#: episode once); the oldest go first beyond :data:`CACHE_SIZE`.
_CACHE: OrderedDict = OrderedDict()
CACHE_SIZE = 1024


def baseline(scene, points, heading: float | None, movers: tuple[Mover, ...], dt: float, t0: float = 0.0,
             k: int = 3, mover_margin: float = 0.0, deadline: float = math.inf,
             routes: list[Path] | None = None) -> Plan | None:
    """The baseline plan: the earliest arrival over the speed profiles of the ``k`` fastest static routes,
    keeping the scene's clearance plus ``mover_margin`` from the movers; None where no route admits one."""
    key = None
    if routes is None:
        key = (scene, tuple(map(tuple, np.round(np.asarray(points, float), 12))), heading,
               tuple(m.cache_key() for m in movers), dt, t0, k, mover_margin, deadline)
        if key in _CACHE:
            _CACHE.move_to_end(key)
            return _CACHE[key]
    plan = _baseline(scene, points, heading, movers, dt, t0, k, mover_margin, deadline, routes)
    if key is not None:
        _CACHE[key] = plan
        while len(_CACHE) > CACHE_SIZE:
            _CACHE.popitem(last=False)
    return plan


def _baseline(scene, points, heading, movers, dt, t0, k, mover_margin, deadline, routes) -> Plan | None:
    v0 = scene.max_speed
    routes = routes if routes is not None else static_routes(scene, points, heading, k)
    best: Plan | None = None
    for j, path in enumerate(routes):
        if best is not None and t0 + path.duration(v0) >= best.arrival:
            continue  # its static time is a lower bound on any profile along it
        plan = speed_profile(path, movers, t0, dt, v0, scene.clearance + mover_margin,
                             min(deadline, best.arrival if best is not None else math.inf))
        if plan is not None and (best is None or plan.arrival < best.arrival):
            best = Plan(plan.path, plan.t0, plan.dt, plan.speeds, plan.arrival, j)
    return best
