"""Shaping potentials cheap enough to build at every reset: the shortest distance-to-go on a lazy grid.

The shortest path from a point q to a goal g (heading free) is either the segment q-g, or a tangent from q
onto a clearance circle, along it to a node of the scene's tangent graph, through the graph, and off a
circle onto g. Three pieces of that do not depend on g, so they are shared by every goal of a scene:

* :class:`NodeDistances`: the tangent graph's static nodes in travel order and their all-pairs distances
  (one Dijkstra per node, once per scene: 8 ms for the CUMCM scene);
* :class:`Departures`: for each point of a grid, its legal tangents onto the circles and the node each
  leads to, with its length (computed when a grid point is first needed, then kept);
* per goal, :class:`GoalPotential` needs only the last legs (tangents from every circle onto g, one batched
  clearance check) and a minimum over them to know every node's distance to g, about 0.3 ms.

A grid point's value is then exact: the best of the direct segment (checked once per goal and grid point)
and min_j (departure_j + node distance). Between grid points the potential is bilinear; where a cell's four
corners are legal the distance is 1-Lipschitz there, so the error is at most spacing x sqrt(2), the bound
the tests check. A corner inside a margin takes its best legal neighbour plus their distance.
"""

from __future__ import annotations

import math
from functools import cached_property

import numpy as np
from scipy.sparse.csgraph import dijkstra

from sweeper_env import geometry
from sweeper_env.planner.graph import DIRECTIONS, TOL, GraphQuery, TangentGraph

TWO_PI = 2.0 * math.pi
#: A missing corner brings in the grid points within this many cells of its cell (a 2 x BLOCK square).
BLOCK = 2


class NodeDistances:
    """The static nodes of a tangent graph grouped by (circle, direction) in travel order, with the
    legality of each chain arc to the next node and the all-pairs shortest distances between nodes."""

    def __init__(self, graph: TangentGraph):
        self.graph = graph
        circle, angle, direction, _ = graph.static_nodes
        n = graph.n_static_nodes
        group = circle * 2 + (direction < 0)
        key = np.mod(angle * direction, TWO_PI)
        self.order = np.lexsort((key, group))  # sorted position -> static node id
        self.group, self.key = group[self.order], key[self.order]
        bounds = np.searchsorted(self.group, np.arange(2 * len(graph.radii) + 1))
        self.group_start, self.group_end = bounds[:-1], bounds[1:]
        positions = np.arange(n)
        last = positions == self.group_end[self.group] - 1
        nxt = positions + 1
        nxt[last] = self.group_start[self.group[last]]
        # a static chain arc was checked when the graph was built; it is legal iff it made it into the graph
        self.next_ok = graph.static_arc_ok[self.order] if n else np.zeros(0, bool)
        self.sorted_key = self.group * 10.0 + self.key  # (group, key) as one searchable number

    @cached_property
    def distance(self) -> np.ndarray:
        """(n, n) shortest distances between static nodes (by node id); inf where unreachable."""
        if self.graph.n_static_nodes == 0:
            return np.zeros((0, 0))
        matrix = GraphQuery(self.graph, [], []).matrix[: self.graph.n_static_nodes, : self.graph.n_static_nodes]
        return dijkstra(matrix, directed=True)

    def landing(self, circle: np.ndarray, direction: np.ndarray, point_angle: np.ndarray, forward: bool):
        """For tangent points on (circle, direction) at ``point_angle``: the static node reached along the
        circle (the next one if ``forward``, else the previous), the sweep between, whether that arc lies
        inside a legal chain arc, and whether the circle has nodes at all."""
        group = circle * 2 + (direction < 0)
        key = np.mod(point_angle * direction, TWO_PI)
        gs, ge = self.group_start[group], self.group_end[group]
        has = ge > gs
        top = max(len(self.key) - 1, 0)
        pos = np.searchsorted(self.sorted_key, group * 10.0 + key, side="left" if forward else "right")
        if forward:
            pos = np.where(pos >= ge, gs, pos)
            prev = np.where(pos == gs, ge - 1, pos - 1)
            at = np.clip(pos, 0, top)
            sweep = np.mod(self.key[at] - key, TWO_PI)
            trusted = self.next_ok[np.clip(prev, 0, top)]
        else:
            pos = np.where(pos <= gs, ge, pos) - 1
            at = np.clip(pos, 0, top)
            sweep = np.mod(key - self.key[at], TWO_PI)
            trusted = self.next_ok[at]
        node = self.order[at] if len(self.order) else np.zeros_like(at)
        return node, sweep, trusted, has


class Departures:
    """Per grid point: the legal tangents onto the clearance circles, and where each lands.

    For grid point q and candidate (circle, direction) j: ``line`` |q t| (inf where the tangent does not
    exist or breaks the rules), ``key`` the travel angle of t on the circle, ``to_next`` the sweep from t to
    the next static node ``node``, and ``arc_ok`` whether that arc is legal.
    """

    def __init__(self, graph: TangentGraph, spacing: float, nodes: NodeDistances | None = None):
        self.graph = graph
        self.scene = graph.scene
        self.nodes = nodes or NodeDistances(graph)
        self.spacing = float(spacing)
        x0, y0, x1, y1 = self.scene.bounds
        self.origin = np.array([x0, y0])
        self.shape = (int(np.ceil((x1 - x0) / spacing)) + 1, int(np.ceil((y1 - y0) / spacing)) + 1)
        n_points, n_cand = self.shape[0] * self.shape[1], 2 * len(graph.radii)
        self.radius = np.repeat(graph.radii, 2)  # of candidate j
        self.node = np.zeros((n_points, n_cand), np.int32)
        self.line = np.full((n_points, n_cand), np.inf)
        self.key = np.zeros((n_points, n_cand))
        self.to_next = np.zeros((n_points, n_cand))
        self.arc_ok = np.zeros((n_points, n_cand), bool)
        self.legal = np.zeros(n_points, bool)
        self.known = np.zeros(n_points, bool)

    def point(self, index: np.ndarray) -> np.ndarray:
        i, j = np.divmod(np.asarray(index), self.shape[1])
        return self.origin + self.spacing * np.stack([i, j], axis=-1)

    def ensure(self, index: np.ndarray) -> None:
        """Compute the departures of grid points ``index`` not computed yet."""
        todo = np.unique(index[~self.known[index]])
        if len(todo):
            out = departures(self.graph, self.nodes, self.point(todo))
            for name, value in zip(("node", "line", "key", "to_next", "arc_ok", "legal"), out):
                getattr(self, name)[todo] = value
            self.known[todo] = True

    def cost(self, index: np.ndarray) -> np.ndarray:
        """Length from grid points ``index`` to each candidate's next node (inf where illegal)."""
        return np.where(self.arc_ok[index], self.line[index] + self.radius * self.to_next[index], np.inf)


def departures(graph: TangentGraph, nodes: NodeDistances, points: np.ndarray):
    """Every tangent from each point onto a circle (see :class:`Departures`): (node, line, key, to_next,
    arc_ok), each (N, C), and whether each point is legal (N,)."""
    scene = graph.scene
    p = np.asarray(points, float).reshape(-1, 2)
    c_count = len(graph.radii)
    c = np.repeat(np.arange(c_count), 2)
    d = np.tile(DIRECTIONS, c_count)
    _, t_to, _, ok = geometry.bitangents(p[:, None], 0.0, 1.0, graph.centers[c][None], graph.radii[c][None], d[None])
    rel = t_to - graph.centers[c][None]
    angle = np.arctan2(rel[..., 1], rel[..., 0])
    cc, dd = np.broadcast_to(c, angle.shape), np.broadcast_to(d, angle.shape)
    node, sweep, trusted, has = nodes.landing(cc, dd, angle, forward=True)
    legal_point = scene.clearance_at(p) >= scene.clearance - TOL
    ok &= has & legal_point[:, None]
    flat = np.flatnonzero(ok.ravel())
    ends = t_to.reshape(-1, 2)[flat]
    good = geometry.min_clearance_segments(scene, p[flat // len(c)], ends, scene.clearance) >= scene.clearance - TOL
    good &= scene.inside_bounds(ends)
    seg_ok = np.zeros(ok.size, bool)
    seg_ok[flat[good]] = True
    arc_ok = seg_ok & trusted.ravel()
    check = np.flatnonzero(seg_ok & ~arc_ok)
    if len(check):
        arc_ok[check] = _arcs_legal(graph, c[check % len(c)], angle.ravel()[check], (sweep * dd).ravel()[check])
    line = np.where(seg_ok.reshape(ok.shape), np.hypot(*(t_to - p[:, None]).transpose(2, 0, 1)), np.inf)
    key = np.mod(angle * d[None], TWO_PI)
    return node.astype(np.int32), line, key, sweep, arc_ok.reshape(ok.shape), legal_point


def _arcs_legal(graph: TangentGraph, circle: np.ndarray, start: np.ndarray, signed_sweep: np.ndarray) -> np.ndarray:
    scene = graph.scene
    center, radius = graph.centers[circle], graph.radii[circle]
    ok = geometry.min_clearance_arcs(scene, center, radius, start, signed_sweep, scene.clearance) >= scene.clearance - TOL
    return ok & geometry.arc_bounds_ok(center, radius, start, signed_sweep, scene.bounds)


class GoalPotential:
    """The shortest distance-to-go to ``goal`` (heading free), exact on a grid and bilinear between.

    ``at(x, y)`` costs a few microseconds once its cell's corners are known; they are computed on first use.
    """

    def __init__(self, departures: Departures, goal: np.ndarray):
        self.dep = departures
        self.graph = departures.graph
        self.scene = self.graph.scene
        self.goal = np.asarray(goal, float)
        self.spacing = departures.spacing
        self.shape = departures.shape
        self.values = np.full(self.shape[0] * self.shape[1], np.nan)
        self.node_to_goal = self._node_distances()

    def _node_distances(self) -> np.ndarray:
        """Every static node's shortest distance to the goal: min over the last legs off a circle onto it.

        Keeps, per candidate (circle, direction), the last leg's tangent point (as a travel angle) and
        length, for paths that touch one circle between two of its nodes (:meth:`grid_values`).
        """
        g, nodes = self.graph, self.dep.nodes
        c = np.repeat(np.arange(len(g.radii)), 2)
        d = np.tile(DIRECTIONS, len(g.radii))
        t_from, _, _, ok = geometry.bitangents(g.centers[c], g.radii[c], d, self.goal[None], 0.0, 1.0)
        rel = t_from - g.centers[c]
        angle = np.arctan2(rel[:, 1], rel[:, 0])
        node, sweep, trusted, has = nodes.landing(c, d, angle, forward=False)
        ok[ok] &= geometry.min_clearance_segments(self.scene, t_from[ok], np.broadcast_to(self.goal, (int(ok.sum()), 2)),
                                                  self.scene.clearance) >= self.scene.clearance - TOL
        ok &= self.scene.inside_bounds(t_from)
        self.leg_key = np.mod(angle * d, TWO_PI)
        self.leg_line = np.where(ok, np.hypot(*(self.goal - t_from).T), np.inf)
        ok &= has
        check = np.flatnonzero(ok & ~trusted)
        if len(check):
            ok[check] = _arcs_legal(g, c[check], angle[check] - d[check] * sweep[check], d[check] * sweep[check])
        legs = np.flatnonzero(ok)
        if not legs.size or g.n_static_nodes == 0:
            return np.full(g.n_static_nodes, np.inf)
        last = sweep[legs] * g.radii[c[legs]] + self.leg_line[legs]
        return np.min(nodes.distance[:, node[legs]] + last[None], axis=1)

    def grid_values(self, index: np.ndarray) -> np.ndarray:
        """Exact distance-to-go at grid points ``index`` (inf inside a margin), computed once each."""
        index = np.asarray(index)
        todo = np.unique(index[np.isnan(self.values[index])])
        if len(todo):
            dep = self.dep
            dep.ensure(todo)
            p = dep.point(todo)
            via = np.full(len(todo), np.inf)
            if self.node_to_goal.size:  # onto a circle, to its next node, through the graph, off onto the goal
                via = np.min(dep.cost(todo) + self.node_to_goal[dep.node[todo]], axis=1)
            # onto a circle and off it again onto the goal before reaching a node
            between = np.mod(self.leg_key[None] - dep.key[todo], TWO_PI)
            one = np.isfinite(dep.line[todo]) & np.isfinite(self.leg_line)[None] & (between <= dep.to_next[todo] + 1e-12)
            unsure = one & ~dep.arc_ok[todo]  # its arc lies in a chain arc broken further on: check it
            if unsure.any():
                r, j = np.nonzero(unsure)
                d = np.where(j % 2 == 0, 1.0, -1.0)
                start = (dep.key[todo][r, j]) * d
                one[r, j] = _arcs_legal(self.graph, j // 2, start, d * between[r, j])
            length = dep.line[todo] + dep.radius[None] * between + self.leg_line[None]
            via = np.minimum(via, np.min(np.where(one, length, np.inf), axis=1))
            direct = np.hypot(*(self.goal - p).T)
            legal = dep.legal[todo]
            maybe = legal & (direct < via)  # the segment can only matter where it would be shorter
            if maybe.any():
                seen = geometry.min_clearance_segments(self.scene, p[maybe], np.broadcast_to(self.goal, (int(maybe.sum()), 2)),
                                                       self.scene.clearance) >= self.scene.clearance - TOL
                via[np.flatnonzero(maybe)[seen]] = direct[maybe][seen]
            self.values[todo] = np.where(legal, via, np.inf)
        return self.values[index]

    def at(self, x: float, y: float) -> float:
        """The potential at (x, y): bilinear between the exact values at its cell's corners."""
        s = self.spacing
        nx, ny = self.shape
        px = min(max((x - self.dep.origin[0]) / s, 0.0), nx - 1 - 1e-9)
        py = min(max((y - self.dep.origin[1]) / s, 0.0), ny - 1 - 1e-9)
        i, j = int(px), int(py)
        fx, fy = px - i, py - j
        k = i * ny + j
        v = self.values
        a, b, c, d = v[k], v[k + ny], v[k + 1], v[k + ny + 1]
        if a != a or b != b or c != c or d != d:  # NaN: a corner not computed yet
            self.grid_values(self.block(i, j))
            a, b, c, d = v[k], v[k + ny], v[k + 1], v[k + ny + 1]
        if not (a < math.inf and b < math.inf and c < math.inf and d < math.inf):
            a, b, c, d = _fill_margin(np.array([a, b, c, d]), s)
        return float((a * (1 - fx) + b * fx) * (1 - fy) + (c * (1 - fx) + d * fx) * fy)

    def __call__(self, points: np.ndarray) -> np.ndarray:
        """The potential (N,) at points (N, 2), vectorised (the corners needed are computed in one batch)."""
        p = (np.asarray(points, float).reshape(-1, 2) - self.dep.origin) / self.spacing
        nx, ny = self.shape
        p[:, 0] = np.clip(p[:, 0], 0, nx - 1 - 1e-9)
        p[:, 1] = np.clip(p[:, 1], 0, ny - 1 - 1e-9)
        i = p.astype(int)
        f = p - i
        k = i[:, 0] * ny + i[:, 1]
        corners = np.stack([k, k + ny, k + 1, k + ny + 1], axis=1)
        v = self.grid_values(corners.ravel()).reshape(-1, 4)
        bad = ~np.isfinite(v).all(axis=1)
        if bad.any():
            v[bad] = np.array([_fill_margin(row, self.spacing) for row in v[bad]])
        fx, fy = f[:, 0], f[:, 1]
        return (v[:, 0] * (1 - fx) + v[:, 1] * fx) * (1 - fy) + (v[:, 2] * (1 - fx) + v[:, 3] * fx) * fy

    def block(self, i: int, j: int, reach: int = BLOCK) -> np.ndarray:
        """Grid points around cell (i, j): computed together, one batched call costs about what one does."""
        nx, ny = self.shape
        ii = np.arange(max(i - reach + 1, 0), min(i + reach + 1, nx))
        jj = np.arange(max(j - reach + 1, 0), min(j + reach + 1, ny))
        return (ii[:, None] * ny + jj[None]).ravel()

    def exact_at_grid(self, x: float, y: float) -> float:
        """The exact value at the grid point nearest (x, y) (for tests and benchmarks)."""
        i = int(round((x - self.dep.origin[0]) / self.spacing))
        j = int(round((y - self.dep.origin[1]) / self.spacing))
        return float(self.grid_values(np.array([i * self.shape[1] + j]))[0])


def _fill_margin(corners: np.ndarray, spacing: float) -> np.ndarray:
    """Corners inside a margin (inf) take their best legal neighbour in the cell plus their distance."""
    # corners in order (i, j), (i+1, j), (i, j+1), (i+1, j+1): the diagonal pairs are 0-3 and 1-2
    gap = spacing * np.array([[0, 1, 1, 2 ** 0.5], [1, 0, 2 ** 0.5, 1], [1, 2 ** 0.5, 0, 1], [2 ** 0.5, 1, 1, 0]])
    finite = np.isfinite(corners)
    if not finite.any():
        return corners
    best = np.min(np.where(finite[None], corners[None] + gap, np.inf), axis=1)
    return np.where(finite, corners, best)


def bilinear_batch(matrix: np.ndarray, rows: np.ndarray, x: np.ndarray, y: np.ndarray, departures: Departures,
                   potential_of_row) -> np.ndarray:
    """:meth:`GoalPotential.at` for N points at once, the n-th read from row ``rows[n]`` of ``matrix``
    (where ``potential_of_row(r)`` keeps its grid values); missing corners are computed on the way."""
    s = departures.spacing
    nx, ny = departures.shape
    px = np.clip((x - departures.origin[0]) / s, 0.0, nx - 1 - 1e-9)
    py = np.clip((y - departures.origin[1]) / s, 0.0, ny - 1 - 1e-9)
    i, j = px.astype(int), py.astype(int)
    fx, fy = px - i, py - j
    k = i * ny + j
    corners = np.stack([k, k + ny, k + 1, k + ny + 1], axis=1)
    v = matrix[rows[:, None], corners]
    for n in np.flatnonzero(np.isnan(v).any(axis=1)):
        potential = potential_of_row(rows[n])
        block = potential.block(i[n], j[n])
        matrix[rows[n], block] = potential.grid_values(block)
        v[n] = matrix[rows[n], corners[n]]
    for n in np.flatnonzero(~np.isfinite(v).all(axis=1)):
        v[n] = _fill_margin(v[n], s)
    return (v[:, 0] * (1 - fx) + v[:, 1] * fx) * (1 - fy) + (v[:, 2] * (1 - fx) + v[:, 3] * fx) * fy


class TourPotential:
    """Distance-to-go along a tour: to the next waypoint, plus the shortest legs of the rest of the tour.

    ``stage`` k means waypoints ``points[1..k]`` are done and ``points[k+1]`` is next.
    """

    def __init__(self, departures: Departures, points, later_legs: list[float]):
        """``later_legs``: the shortest lengths of the legs after the first (points[1] -> points[2], ...)."""
        if len(later_legs) != len(points) - 2:
            raise ValueError(f"{len(points)} points have {len(points) - 2} later legs, got {len(later_legs)}")
        self.legs = [GoalPotential(departures, p) for p in points[1:]]
        # rest[k]: length of the legs after the one leading to points[k + 1]
        self.rest = np.r_[np.cumsum(later_legs[::-1])[::-1], 0.0]

    def at(self, x: float, y: float, stage: int) -> float:
        return self.legs[stage].at(x, y) + float(self.rest[stage])
