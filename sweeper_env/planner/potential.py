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
from scipy import sparse
from scipy.sparse.csgraph import dijkstra

from sweeper_env import geometry, kernels
from sweeper_env.planner.field import checked_points
from sweeper_env.planner.graph import DIRECTIONS, TOL, GraphQuery, TangentGraph

TWO_PI = 2.0 * math.pi
#: A missing corner brings in the grid points within this many cells of its cell (a 2 x BLOCK square).
BLOCK = 2
#: Grid points a departure table has room for before it first grows (it doubles from there).
FIRST_ROWS = 256
#: The departure tables: (name, dtype, shape of a grid point's row; "C" is the number of candidates).
_TABLES = (("node", np.int32, ("C",)), ("line", float, ("C",)), ("key", float, ("C",)), ("to_next", float, ("C",)),
           ("arc_ok", bool, ("C",)), ("legal", bool, ()), ("corner", float, ("C", 2)))
#: :attr:`GoalPotential.pick` codes beside a candidate's index: the route goes straight to the goal / no value.
PICK_GOAL, PICK_NONE = -1, -2
#: The pick's dtype (a scene of up to 16,383 obstacle corners).
PICK_DTYPE = np.int16


class NodeDistances:
    """The static nodes of a tangent graph grouped by (circle, direction) in travel order, with the
    legality of each chain arc to the next node, and every node's distance to a goal (:meth:`to_goal`).

    ``all_pairs``: from the all-pairs shortest distances between nodes (one Dijkstra per node, once per scene:
    right for a scene that serves many goals); otherwise one Dijkstra per goal (right for a scene drawn for one
    episode, where the all-pairs table would cost 30 times what its one goal needs).
    """

    def __init__(self, graph: TangentGraph, all_pairs: bool = True):
        self.graph = graph
        self.all_pairs = bool(all_pairs)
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
        return dijkstra(self._matrix, directed=True)

    @cached_property
    def _matrix(self):
        """The static graph's (n, n) sparse matrix of edge lengths (the all-pairs table has always been computed
        on a fresh query's; a drawn scene's Dijkstras take the one the graph was built with, the same edges)."""
        n = self.graph.n_static_nodes
        if not self.all_pairs:
            return self.graph.static_matrix.tocsr()
        return GraphQuery(self.graph, [], []).matrix[:n, :n].tocsr()

    def to_goal(self, node: np.ndarray, last: np.ndarray) -> np.ndarray:
        """Every static node's shortest distance to a goal whose last legs leave nodes ``node`` with lengths
        ``last`` (the best over those legs; inf where none is reachable)."""
        if self.all_pairs:
            return np.min(self.distance[:, node] + last[None], axis=1)
        n = self.graph.n_static_nodes
        into = np.full(n, np.inf)
        np.minimum.at(into, node, last)
        legs = np.flatnonzero(np.isfinite(into))
        # the reversed graph with a sink beyond node n: the sink's distances there are the nodes' to the goal
        m = self._matrix
        edges = sparse.coo_matrix((np.r_[m.data, into[legs]], (np.r_[m.indices, np.full(len(legs), n)],
                                                               np.r_[np.repeat(np.arange(n), np.diff(m.indptr)), legs])),
                                  shape=(n + 1, n + 1)).tocsr()
        return dijkstra(edges, directed=True, indices=n)[:n]

    def landing(self, circle: np.ndarray, direction: np.ndarray, point_angle: np.ndarray, forward: bool):
        """For tangent points on (circle, direction) at ``point_angle``: the static node reached along the
        circle (the next one if ``forward``, else the previous), the sweep between, whether that arc lies
        inside a legal chain arc, and whether the circle has nodes at all."""
        group = circle * 2 + (direction < 0)
        key = np.mod(point_angle * direction, TWO_PI)
        if not len(self.key):  # no tangent joins two obstacles (one obstacle, say): no node to land on
            none = np.zeros(np.shape(key), int)
            return none, np.zeros(np.shape(key)), none.astype(bool), none.astype(bool)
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
    the next static node ``node``, ``arc_ok`` whether that arc is legal, and ``corner`` the point t itself (a
    route's first corner, which a goal's potential keeps as the index j: :attr:`GoalPotential.pick`).
    """

    def __init__(self, graph: TangentGraph, spacing: float, nodes: NodeDistances | None = None, all_pairs: bool = True):
        self.graph = graph
        self.scene = graph.scene
        self.nodes = nodes or NodeDistances(graph, all_pairs)
        self.spacing = float(spacing)
        x0, y0, x1, y1 = self.scene.bounds
        self.origin = np.array([x0, y0])
        self.shape = (int(np.ceil((x1 - x0) / spacing)) + 1, int(np.ceil((y1 - y0) / spacing)) + 1)
        n_points, self.n_cand = self.shape[0] * self.shape[1], 2 * len(graph.radii)
        if self.n_cand > np.iinfo(PICK_DTYPE).max:  # a pick names a candidate in PICK_DTYPE
            raise ValueError(f"a scene of {len(graph.radii)} clearance circles is beyond the shaping potential's "
                             f"{np.iinfo(PICK_DTYPE).max // 2}")
        self.radius = np.repeat(graph.radii, 2)  # of candidate j
        # the tables hold a row per grid point computed so far, in the order computed: ``slot`` maps a grid point
        # to its row (-1: not yet). A drawn scene's episode visits a few hundred points of 10,201, so its reset
        # builds no full-grid tables (tens of MB); a fixed scene's fill in as its episodes go.
        self.slot = np.full(n_points, -1, np.int64)
        self.used = 0
        self._tables(FIRST_ROWS)

    def _tables(self, rows: int) -> None:
        """(Re)allocate the tables with room for ``rows`` grid points, keeping the rows computed so far."""
        c, old = self.n_cand, self.used
        for name, dtype, shape in _TABLES:
            table = np.empty((rows,) + tuple(c if n == "C" else n for n in shape), dtype)
            if old:
                table[:old] = getattr(self, name)[:old]
            setattr(self, name, table)

    @property
    def known(self) -> np.ndarray:
        """Whether each grid point's departures are computed."""
        return self.slot >= 0

    def point(self, index: np.ndarray) -> np.ndarray:
        i, j = np.divmod(np.asarray(index), self.shape[1])
        return self.origin + self.spacing * np.stack([i, j], axis=-1)

    def ensure(self, index: np.ndarray) -> np.ndarray:
        """Compute the departures of grid points ``index`` not computed yet; their rows in the tables."""
        index = np.asarray(index)
        slots = self.slot[index]
        if len(slots) and slots.min() >= 0:  # all known (the whole grid, once a run has gone on a while)
            return slots
        todo = np.unique(index[slots < 0])
        if len(todo):
            out = departures(self.graph, self.nodes, self.point(todo))
            if self.used + len(todo) > len(self.legal):  # doubled, up to the whole grid
                self._tables(max(min(2 * len(self.legal), len(self.slot)), self.used + len(todo)))
            rows = np.arange(self.used, self.used + len(todo))
            for (name, _, _), value in zip(_TABLES, out):
                getattr(self, name)[rows] = value
            self.slot[todo] = rows
            self.used += len(todo)
        return self.slot[index]

    def cost(self, rows: np.ndarray) -> np.ndarray:
        """Length from the grid points of table ``rows`` (:meth:`ensure`'s) to each candidate's next node (inf
        where illegal)."""
        return np.where(self.arc_ok[rows], self.line[rows] + self.radius * self.to_next[rows], np.inf)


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
    # the tangent point again, from its travel angle (the arithmetic the route hint's corners have always had)
    back = key * d[None]
    corner = graph.centers[c][None] + graph.radii[c][None, :, None] * np.stack([np.cos(back), np.sin(back)], axis=-1)
    return node.astype(np.int32), line, key, sweep, arc_ok.reshape(ok.shape), legal_point, corner


def node_distances_to(departures: Departures, goal: np.ndarray) -> np.ndarray:
    """Every static node's shortest distance to ``goal`` (inf where none reaches it): a goal potential's
    :attr:`GoalPotential.node_to_goal`, without its grid."""
    return _last_legs(departures, np.asarray(goal, float).reshape(1, 2))[0][0]


#: How far (radians) a tangent point must lie from a static node for :func:`reaches_from` to place it between two.
_APART = 1e-9


def reaches_from(departures: Departures, to_goal: np.ndarray, circles: list, compiled: bool | None = None) -> bool:
    """Whether the planner's query graph from start ``circles`` (a pose's turning circles,
    :func:`~sweeper_env.planner.graph.pose_terminal`) to a goal surely holds a path, given every static node's
    distance ``to_goal`` (:attr:`GoalPotential.node_to_goal`).

    A path it is sure of: along a start circle (a legal arc) onto a legal tangent to a clearance circle, landing
    inside a legal chain arc of the static graph, on to the static node ending that arc, and from there to the
    goal (a finite distance). The arc and the tangent are computed by the functions :class:`GraphQuery` uses,
    candidate for candidate; the pieces of a legal chain arc and the static graph's edges are the query's
    without a check. So True is the query's answer, in a fraction of its time; False leaves the question to
    the query (a path may leave another way).

    The compiled loop of :mod:`sweeper_env.kernels.potential` (where ``compiled``, by default where numba is on)
    stops at the first such path; the array passes here are its reference.
    """
    g, nodes = departures.graph, departures.nodes
    n_sc = len(g.radii)
    if not n_sc or not g.n_static_nodes or not circles or not np.isfinite(to_goal).any():
        return False
    if kernels.AVAILABLE if compiled is None else compiled:
        from sweeper_env.kernels import potential as kp

        scene = g.scene
        start = np.array([[*c.center, c.radius, c.direction, c.angle] for c in circles], float).T.copy()
        return bool(kp.reaches(*start, g.centers[:, 0].copy(), g.centers[:, 1].copy(), g.radii, g.cone_start,
                               g.cone_width, nodes.group_start, nodes.group_end, nodes.sorted_key, nodes.key, nodes.order,
                               nodes.next_ok, np.asarray(to_goal, float), _APART, *scene.bounds, scene.clearance, TOL,
                               *geometry.kernel_arrays(scene)))
    centers = np.concatenate([g.centers, np.array([c.center for c in circles], float)])
    radii = np.concatenate([g.radii, np.array([c.radius for c in circles], float)])
    tdir = np.array([c.direction for c in circles], float)
    tang = np.array([c.angle for c in circles], float)
    # the query's first candidates: each start circle onto each clearance circle, either way round
    a, b, dd = np.meshgrid(n_sc + np.arange(len(circles)), np.arange(n_sc), DIRECTIONS, indexing="ij")
    cf, ct, dt = a.ravel(), b.ravel(), dd.ravel()
    df = tdir[cf - n_sc]
    keep, t1, t2 = g._tangents(centers, radii, cf, df, ct, dt)
    cf, df, ct, dt = cf[keep], df[keep], ct[keep], dt[keep]
    rel = t2 - centers[ct]
    arrival = np.arctan2(rel[:, 1], rel[:, 0])
    node, ahead, trusted, has = nodes.landing(ct, dt, arrival, forward=True)
    _, behind, _, _ = nodes.landing(ct, dt, arrival, forward=False)
    # strictly between two static nodes, so that the query's travel order puts it where the landing does
    land = np.flatnonzero(has & trusted & (ahead > _APART) & (behind > _APART) & np.isfinite(to_goal[node]))
    if not len(land):
        return False
    cf, df, t1 = cf[land], df[land], t1[land]
    rel = t1 - centers[cf]
    start = tang[cf - n_sc]
    sweep = geometry.sweep(start, np.arctan2(rel[:, 1], rel[:, 0]), df)
    return bool(g._arcs_ok(centers[cf], radii[cf], start, df * sweep).any())


def _arcs_legal(graph: TangentGraph, circle: np.ndarray, start: np.ndarray, signed_sweep: np.ndarray) -> np.ndarray:
    scene = graph.scene
    center, radius = graph.centers[circle], graph.radii[circle]
    ok = geometry.min_clearance_arcs(scene, center, radius, start, signed_sweep, scene.clearance) >= scene.clearance - TOL
    return ok & geometry.arc_bounds_ok(center, radius, start, signed_sweep, scene.bounds)


class GoalPotential:
    """The shortest distance-to-go to ``goal`` (heading free), exact on a grid and bilinear between.

    ``at(x, y)`` costs a few microseconds once its cell's corners are known; they are computed on first use.
    :meth:`many` builds the potentials of many goals, and :func:`fill` their missing grid values, in one
    batched clearance check each.
    """

    def __init__(self, departures: Departures, goal: np.ndarray, _legs: tuple | None = None,
                 storage: tuple[np.ndarray, np.ndarray] | None = None):
        """``storage``: (values (P,) float, pick (P,) int16 or None) arrays to keep the grid in, values all NaN (a
        row of a pool that many potentials gather from; a pick of None keeps no first corners); by default the
        potential allocates its own."""
        self.dep = departures
        self.graph = departures.graph
        self.scene = self.graph.scene
        self.goal = np.asarray(goal, float)
        self.spacing = departures.spacing
        self.shape = departures.shape
        points = self.shape[0] * self.shape[1]
        if storage is None:
            storage = np.full(points, np.nan), np.full(points, PICK_NONE, PICK_DTYPE)
        # per grid point: the exact distance-to-go, and where its shortest route first touches a clearance
        # circle: the departure candidate whose tangent point that is (Departures.corner), or PICK_GOAL where
        # the route goes straight to the goal (PICK_NONE where there is no value)
        self.values, self.pick = storage
        self.node_to_goal, self.leg_key, self.leg_line = _legs if _legs is not None else _last_legs(departures, self.goal[None])[0]

    @classmethod
    def many(cls, departures: Departures, goals: np.ndarray, storage: list | None = None) -> list["GoalPotential"]:
        """The potentials of ``goals`` (K, 2), their last legs checked in one batch (``storage``: one
        (values, pick) pair per goal, as for the constructor)."""
        legs = _last_legs(departures, np.asarray(goals, float))
        storage = storage if storage is not None else [None] * len(goals)
        return [cls(departures, g, leg, st) for g, leg, st in zip(goals, legs, storage)]

    def grid_values(self, index: np.ndarray) -> np.ndarray:
        """Exact distance-to-go at grid points ``index`` (inf inside a margin), computed once each."""
        index = np.asarray(index)
        fill([self], [index])
        return self.values[index]

    def at(self, x: float, y: float) -> float:
        """The potential at (x, y): bilinear between the exact values at its cell's corners (a ValueError for a
        point that is not finite or lies outside the bounds)."""
        x0, y0, x1, y1 = self.scene.bounds
        if not (x0 - 1e-9 <= x <= x1 + 1e-9 and y0 - 1e-9 <= y <= y1 + 1e-9):  # NaN fails this too
            raise ValueError(f"point ({x!r}, {y!r}) is {'not finite' if x != x or y != y else 'outside the bounds ' + str(self.scene.bounds)}")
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
        """The potential (N,) at points (N, 2), vectorised (the corners needed are computed in one batch); a
        point that is not finite or lies outside the bounds is a ValueError naming it."""
        p = (checked_points(self.scene, points) - self.dep.origin) / self.spacing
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
            v[bad] = _fill_margin(v[bad], self.spacing)
        fx, fy = f[:, 0], f[:, 1]
        return (v[:, 0] * (1 - fx) + v[:, 1] * fx) * (1 - fy) + (v[:, 2] * (1 - fx) + v[:, 3] * fx) * fy

    def block(self, i: int, j: int, reach: int = BLOCK) -> np.ndarray:
        """Grid points around cell (i, j): computed together, one batched call costs about what one does."""
        nx, ny = self.shape
        ii = np.arange(max(i - reach + 1, 0), min(i + reach + 1, nx))
        jj = np.arange(max(j - reach + 1, 0), min(j + reach + 1, ny))
        return (ii[:, None] * ny + jj[None]).ravel()

    def first_corner(self, x: float, y: float) -> np.ndarray:
        """Where the shortest route from the grid point nearest (x, y) (of its cell's legal corners) first
        touches a clearance circle, or the goal where the goal is in sight: the route's next corner."""
        s = self.spacing
        nx, ny = self.shape
        px = min(max((x - self.dep.origin[0]) / s, 0.0), nx - 1 - 1e-9)
        py = min(max((y - self.dep.origin[1]) / s, 0.0), ny - 1 - 1e-9)
        i, j = int(px), int(py)
        corners = np.array([i * ny + j, (i + 1) * ny + j, i * ny + j + 1, (i + 1) * ny + j + 1])
        if np.isnan(self.values[corners]).any():
            self.grid_values(self.block(i, j))
        order = np.argsort(np.hypot(px - np.array([i, i + 1, i, i + 1]), py - np.array([j, j, j + 1, j + 1])), kind="stable")
        for k in corners[order]:
            if np.isfinite(self.values[k]):
                return route_corners(self.dep, np.array([k]), self.pick[[k]], self.goal[None])[0]
        return self.goal

    def exact_at_grid(self, x: float, y: float) -> float:
        """The exact value at the grid point nearest (x, y) (for tests and benchmarks)."""
        i = int(round((x - self.dep.origin[0]) / self.spacing))
        j = int(round((y - self.dep.origin[1]) / self.spacing))
        return float(self.grid_values(np.array([i * self.shape[1] + j]))[0])


def _last_legs(departures: Departures, goals: np.ndarray, compiled: bool | None = None) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Per goal: every static node's shortest distance to it (min over the last legs off a circle onto it),
    and per candidate (circle, direction) the last leg's tangent point (a travel angle) and length, kept
    for paths touching one circle between two of its nodes. All goals' legs are checked in one batch: by the
    compiled loops of :mod:`sweeper_env.kernels.potential` where ``compiled`` (by default where numba is on),
    else by :func:`_last_legs_numpy`, the reference; the two agree bit for bit."""
    compiled = kernels.AVAILABLE if compiled is None else compiled
    if not compiled or not len(goals):
        return _last_legs_numpy(departures, goals)
    from sweeper_env.kernels import potential as kp

    g, nodes, scene = departures.graph, departures.nodes, departures.scene
    c_count = len(g.radii)
    shape = (len(goals), 2 * c_count)
    node, check = np.empty(shape, np.int64), np.empty(shape, np.bool_)
    sweep, angle, key, line, ok = np.empty(shape), np.empty(shape), np.empty(shape), np.empty(shape), np.empty(shape, np.bool_)
    centers = np.repeat(g.centers, 2, axis=0)
    x0, y0, x1, y1 = scene.bounds
    if kp.last_legs(np.ascontiguousarray(goals, float), centers[:, 0].copy(), centers[:, 1].copy(), departures.radius,
                    np.tile(DIRECTIONS, c_count), nodes.group_start, nodes.group_end, nodes.sorted_key, nodes.key,
                    nodes.order, nodes.next_ok, x0, y0, x1, y1, scene.clearance, TOL, *geometry.kernel_arrays(scene),
                    node, sweep, angle, key, line, ok, check):
        r, j = np.nonzero(check)  # legs whose arc from the node lies in a chain arc broken further on
        d = np.where(j % 2 == 0, 1.0, -1.0)
        ok[r, j] = _arcs_legal(g, j // 2, angle[r, j] - d * sweep[r, j], d * sweep[r, j])
    if nodes.all_pairs:
        to_goal = np.empty((len(goals), g.n_static_nodes))
        kp.to_goal(nodes.distance, node, sweep, line, ok, departures.radius, to_goal)
    else:
        to_goal = [_to_goal_of(nodes, node[k], sweep[k], line[k], ok[k], departures.radius) for k in range(len(goals))]
    return [(to_goal[k], key[k], line[k]) for k in range(len(goals))]


def _to_goal_of(nodes: NodeDistances, node: np.ndarray, sweep: np.ndarray, line: np.ndarray, ok: np.ndarray,
                radius: np.ndarray) -> np.ndarray:
    """One goal's node distances from its last legs (candidates where ``ok``)."""
    legs = np.flatnonzero(ok)
    if not legs.size or nodes.graph.n_static_nodes == 0:
        return np.full(nodes.graph.n_static_nodes, np.inf)
    return nodes.to_goal(node[legs], sweep[legs] * radius[legs] + line[legs])


def _last_legs_numpy(departures: Departures, goals: np.ndarray) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """:func:`_last_legs` in array passes (the reference)."""
    g, nodes, scene = departures.graph, departures.nodes, departures.scene
    k_goals = len(goals)
    c = np.repeat(np.arange(len(g.radii)), 2)
    d = np.tile(DIRECTIONS, len(g.radii))
    t_from, _, _, ok = geometry.bitangents(g.centers[c][None], g.radii[c][None], d[None], goals[:, None], 0.0, 1.0)
    rel = t_from - g.centers[c][None]
    angle = np.arctan2(rel[..., 1], rel[..., 0])  # (K, C)
    cc, dd = np.broadcast_to(c, angle.shape), np.broadcast_to(d, angle.shape)
    node, sweep, trusted, has = nodes.landing(cc, dd, angle, forward=False)
    row = np.broadcast_to(np.arange(k_goals)[:, None], angle.shape)
    flat = np.flatnonzero(ok)
    ok.ravel()[flat] = geometry.min_clearance_segments(scene, t_from.reshape(-1, 2)[flat], goals[row.ravel()[flat]],
                                                       scene.clearance) >= scene.clearance - TOL
    ok &= scene.inside_bounds(t_from.reshape(-1, 2)).reshape(ok.shape)
    key = np.mod(angle * d[None], TWO_PI)
    line = np.where(ok, np.hypot(*(goals[:, None] - t_from).transpose(2, 0, 1)), np.inf)
    ok &= has
    check = np.flatnonzero((ok & ~trusted).ravel())
    if len(check):
        dc = dd.ravel()[check]
        ok.ravel()[check] = _arcs_legal(g, cc.ravel()[check], angle.ravel()[check] - dc * sweep.ravel()[check],
                                        dc * sweep.ravel()[check])
    return [(_to_goal_of(nodes, node[k], sweep[k], line[k], ok[k], departures.radius), key[k], line[k]) for k in range(k_goals)]


def fill(potentials: list[GoalPotential], indices: list[np.ndarray]) -> None:
    """Compute the missing grid values of ``potentials`` at ``indices`` (one array each), all at once: the
    departures of new grid points in one call, then every (grid point, potential) pair in one pass
    (:func:`grid_values`)."""
    todo = [np.unique(ix[np.isnan(pot.values[ix])]) for pot, ix in zip(potentials, indices)]
    live = [k for k, t in enumerate(todo) if len(t)]
    if not live:
        return
    dep = potentials[live[0]].dep
    point = np.concatenate([todo[k] for k in live])
    owner = np.repeat(np.arange(len(live)), [len(todo[k]) for k in live])  # row -> potential (of live)
    pots = [potentials[k] for k in live]
    value, pick = grid_values(dep, point, dep.ensure(point), owner, pots)
    ends = np.cumsum([len(todo[k]) for k in live])
    for pot, lo, hi in zip(pots, np.r_[0, ends[:-1]], ends):
        pot.values[point[lo:hi]] = value[lo:hi]
        if pot.pick is not None:  # a pool row kept without the route hint has none
            pot.pick[point[lo:hi]] = pick[lo:hi]


def grid_values(dep: Departures, point: np.ndarray, at: np.ndarray, owner: np.ndarray, pots: list[GoalPotential],
                compiled: bool | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The exact distance-to-go (and the pick, see :attr:`GoalPotential.pick`) at grid points ``point`` (their
    departure rows ``at``) of potentials ``pots[owner[n]]``: the compiled loops of
    :mod:`sweeper_env.kernels.potential` where ``compiled`` (by default where numba is on), else
    :func:`grid_values_numpy`. The two agree bit for bit."""
    compiled = kernels.AVAILABLE if compiled is None else compiled
    to_goal, leg_key, leg_line, goal = (_stacked([getattr(p, name) for p in pots])
                                        for name in ("node_to_goal", "leg_key", "leg_line", "goal"))
    if not compiled:
        return grid_values_numpy(dep, point, at, owner, to_goal, leg_key, leg_line, goal)
    from sweeper_env.kernels import potential as kp

    m, c, scene = len(point), dep.n_cand, dep.scene
    via, pick, value = np.empty(m), np.empty(m, np.int64), np.empty(m)
    one, between = np.empty((m, c), np.int8), np.empty((m, c))
    if kp.routes(at, owner, dep.graph.n_static_nodes, dep.node, dep.line, dep.key, dep.to_next, dep.arc_ok, dep.radius,
                 to_goal, leg_key, leg_line, via, pick, one, between):
        r, j = np.nonzero(one == 2)  # arcs inside a chain arc broken further on: checked as the numpy pass does
        d = np.where(j % 2 == 0, 1.0, -1.0)
        one[r, j] = _arcs_legal(dep.graph, j // 2, dep.key[at[r], j] * d, d * between[r, j])
    kp.finish(at, owner, point, dep.line, dep.legal, dep.radius, leg_line, goal, dep.origin[0], dep.origin[1], dep.spacing,
              dep.shape[1], scene.clearance, TOL, one, between, via, pick, *geometry.kernel_arrays(scene), value)
    return value, pick


def _stacked(arrays: list[np.ndarray]) -> np.ndarray:
    """``np.stack(arrays)``, without its checks for the one array a robot's step brings."""
    return arrays[0][None] if len(arrays) == 1 else np.stack(arrays)


def grid_values_numpy(dep: Departures, point: np.ndarray, at: np.ndarray, owner: np.ndarray, to_goal: np.ndarray,
                      leg_key: np.ndarray, leg_line: np.ndarray, goal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`grid_values` in array passes (the reference), from the potentials' stacked node distances
    ``to_goal`` (K, nodes), last legs ``leg_key`` and ``leg_line`` (K, C) and goals (K, 2)."""
    scene = dep.scene
    leg_key, leg_line, goal = leg_key[owner], leg_line[owner], goal[owner]
    via = np.full(len(point), np.inf)
    pick = np.zeros(len(point), np.int64)  # the departure (circle, direction) the best route leaves on
    if dep.graph.n_static_nodes:  # onto a circle, to its next node, through the graph, off onto the goal
        through = dep.cost(at) + to_goal[owner[:, None], dep.node[at]]
        pick = np.argmin(through, axis=1)
        via = through[np.arange(len(point)), pick]
    # onto a circle and off it again onto the goal before reaching a node
    between = np.mod(leg_key - dep.key[at], TWO_PI)
    one = np.isfinite(dep.line[at]) & np.isfinite(leg_line) & (between <= dep.to_next[at] + 1e-12)
    unsure = one & ~dep.arc_ok[at]  # its arc lies in a chain arc broken further on: check it
    if unsure.any():
        r, j = np.nonzero(unsure)
        d = np.where(j % 2 == 0, 1.0, -1.0)
        one[r, j] = _arcs_legal(dep.graph, j // 2, dep.key[at][r, j] * d, d * between[r, j])
    if dep.n_cand:  # a scene without obstacles has no circles to go round
        length = np.where(one, dep.line[at] + dep.radius[None] * between + leg_line, np.inf)
        best_one = np.argmin(length, axis=1)
        shorter = length[np.arange(len(point)), best_one] < via
        pick = np.where(shorter, best_one, pick)
        via = np.where(shorter, length[np.arange(len(point)), best_one], via)
    else:
        pick = np.full(len(point), PICK_GOAL, np.int64)
    legal = dep.legal[at]
    p = dep.point(point)
    direct = np.hypot(*(goal - p).T)
    maybe = np.flatnonzero(legal & (direct < via))  # the segment can only matter where it is shorter
    if len(maybe):
        seen = geometry.min_clearance_segments(scene, p[maybe], goal[maybe], scene.clearance) >= scene.clearance - TOL
        via[maybe[seen]] = direct[maybe[seen]]
        pick[maybe[seen]] = PICK_GOAL
    value = np.where(legal, via, np.inf)
    pick[~np.isfinite(value)] = PICK_NONE
    return value, pick


def route_corners(dep: Departures, index: np.ndarray, pick: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """(M, 2): where the shortest routes from grid points ``index`` first touch a clearance circle, from their
    picks (:attr:`GoalPotential.pick`): the chosen departure's tangent point, the goal (``goal``, (M, 2)) where
    the route goes straight there, NaN where there is no route."""
    out = np.full((len(index), 2), np.nan)
    circle = pick >= 0
    out[circle] = dep.corner[dep.slot[index[circle]], pick[circle]]
    straight = pick == PICK_GOAL
    out[straight] = goal[straight]
    return out


def _fill_margin(corners: np.ndarray, spacing: float) -> np.ndarray:
    """Corners inside a margin (inf) take their best legal neighbour in the cell plus their distance.

    ``corners`` is (4,) or (M, 4), in the order (i, j), (i+1, j), (i, j+1), (i+1, j+1); all-inf rows stay inf.
    """
    gap = spacing * np.array([[0, 1, 1, 2 ** 0.5], [1, 0, 2 ** 0.5, 1], [1, 2 ** 0.5, 0, 1], [2 ** 0.5, 1, 1, 0]])
    finite = np.isfinite(corners)
    best = np.min(np.where(finite[..., None, :], corners[..., None, :] + gap, np.inf), axis=-1)
    return np.where(finite, corners, best)


def _cells(departures: Departures, x: np.ndarray, y: np.ndarray, corners: bool = True):
    """(grid coordinates px, py, cell indices i, j, the cells' corner indices (N, 4)) of N points, the
    corners in the order (i, j), (i+1, j), (i, j+1), (i+1, j+1), as :meth:`GoalPotential.at` takes them."""
    s = departures.spacing
    nx, ny = departures.shape
    # np.minimum/np.maximum: np.clip's numbers, without its 15 us of argument handling
    px = np.minimum(np.maximum((x - departures.origin[0]) / s, 0.0), nx - 1 - 1e-9)
    py = np.minimum(np.maximum((y - departures.origin[1]) / s, 0.0), ny - 1 - 1e-9)
    i, j = px.astype(int), py.astype(int)
    if not corners:
        return px, py, i, j, None
    return px, py, i, j, (i * ny + j)[:, None] + np.array([0, ny, 1, ny + 1])


def fill_cells(matrix: np.ndarray, rows: np.ndarray, i: np.ndarray, j: np.ndarray, potential_of_row,
               picks: np.ndarray | None = None, in_rows: bool = False, reach: int = BLOCK) -> None:
    """Compute the grid values around cells (i[n], j[n]) of the potentials of rows ``rows[n]`` (one batch),
    and copy them into those rows of ``matrix`` (and ``picks``, the rows' first-corner picks, when given).

    ``in_rows``: every one of those potentials keeps its grid in its row of ``matrix`` (and of ``picks``), as a
    pool's do; the missing points are then found, and their values stored, for all rows at once."""
    rows = np.asarray(rows, int)
    pots = [potential_of_row(r) for r in rows]
    if not in_rows:
        blocks = [potential.block(a, b, reach) for potential, a, b in zip(pots, i, j)]
        fill(pots, blocks)
        for potential, block, row in zip(pots, blocks, rows):
            matrix[row, block] = potential.values[block]
            if picks is not None:
                picks[row, block] = potential.pick[block]
        return
    if not len(rows):
        return
    dep = pots[0].dep
    point, owner, live = missing_blocks(dep, matrix, rows, np.asarray(i, np.int64), np.asarray(j, np.int64), reach)
    if not len(point):
        return
    value, pick = grid_values(dep, point, dep.ensure(point), owner, [pots[k] for k in live])
    at = rows[live][owner]
    matrix[at, point] = value
    if picks is not None:
        picks[at, point] = pick


def missing_blocks(departures: Departures, matrix: np.ndarray, rows: np.ndarray, i: np.ndarray, j: np.ndarray,
                   reach: int = BLOCK, compiled: bool | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The grid points around cells (i[n], j[n]) (:func:`block_indices`) that row ``rows[n]`` of ``matrix`` lacks
    (NaN), cell by cell: (points, the index into ``live`` of each point's cell, ``live``: the cells with any).
    One compiled loop where ``compiled`` (by default where numba is on), else array passes (the reference)."""
    if kernels.AVAILABLE if compiled is None else compiled:
        from sweeper_env.kernels import potential as kp

        size = len(i) * (2 * reach) ** 2
        point, owner, live = np.empty(size, np.int64), np.empty(size, np.int64), np.empty(len(i), np.int64)
        count, n_live = kp.missing_blocks(i, j, rows, matrix, departures.shape[0], departures.shape[1], reach, point,
                                          owner, live)
        return point[:count], owner[:count], live[:n_live]
    index, inside = block_indices(departures, i, j, reach)
    which, col = np.nonzero(inside & np.isnan(matrix[rows[:, None], index]))
    new = np.empty(len(which), bool)  # np.nonzero's rows come sorted: each new one starts a cell
    new[:1], new[1:] = True, which[1:] != which[:-1]
    return index[which, col], np.cumsum(new) - 1, which[new]


def block_indices(departures: Departures, i: np.ndarray, j: np.ndarray, reach: int = BLOCK) -> tuple[np.ndarray, np.ndarray]:
    """:meth:`GoalPotential.block` of N cells at once: the grid points (N, (2 reach)^2) around cell (i[n], j[n]),
    and which of them lie on the grid (the others are placeholders)."""
    nx, ny = departures.shape
    offsets = np.arange(1 - reach, reach + 1)
    ii, jj = i[:, None] + offsets, j[:, None] + offsets
    inside = ((ii >= 0) & (ii < nx))[:, :, None] & ((jj >= 0) & (jj < ny))[:, None, :]
    index = np.minimum(np.maximum(ii, 0), nx - 1)[:, :, None] * ny + np.minimum(np.maximum(jj, 0), ny - 1)[:, None, :]
    return index.reshape(len(i), -1), inside.reshape(len(i), -1)


def _gather(matrix: np.ndarray, rows: np.ndarray, i: np.ndarray, j: np.ndarray, corners: np.ndarray,
            potential_of_row, picks: np.ndarray | None = None) -> np.ndarray:
    """The grid values (N, 4) at ``corners``, read from row ``rows[n]`` of ``matrix``; missing ones are
    computed (in one batch) into the potentials and copied into ``matrix`` (and ``picks``, the rows'
    first-corner picks, when given)."""
    v = matrix[rows[:, None], corners]
    missing = np.flatnonzero(np.isnan(v).any(axis=1))
    if len(missing):
        fill_cells(matrix, rows[missing], i[missing], j[missing], potential_of_row, picks)
        v[missing] = matrix[rows[missing][:, None], corners[missing]]
    return v


def cells(departures: Departures, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The grid cells (i, j) of N points."""
    return _cells(departures, x, y, corners=False)[2:4]


def bilinear_batch(matrix: np.ndarray, rows: np.ndarray, x: np.ndarray, y: np.ndarray, departures: Departures,
                   potential_of_row, picks: np.ndarray | None = None) -> np.ndarray:
    """:meth:`GoalPotential.at` for N points at once, the n-th read from row ``rows[n]`` of ``matrix``
    (where ``potential_of_row(r)`` keeps its grid values); missing corners are computed on the way (into
    ``picks`` too, when given)."""
    px, py, i, j, corners = _cells(departures, x, y)
    fx, fy = px - i, py - j
    v = _gather(matrix, rows, i, j, corners, potential_of_row, picks)
    bad = ~np.isfinite(v).all(axis=1)
    if bad.any():
        v[bad] = _fill_margin(v[bad], departures.spacing)
    return (v[:, 0] * (1 - fx) + v[:, 1] * fx) * (1 - fy) + (v[:, 2] * (1 - fx) + v[:, 3] * fx) * fy


def first_corner_batch(matrix: np.ndarray, picks: np.ndarray, rows: np.ndarray, x: np.ndarray, y: np.ndarray,
                       departures: Departures, potential_of_row, goals: np.ndarray) -> np.ndarray:
    """:meth:`GoalPotential.first_corner` for N points at once (``picks[r]`` holds row r's first-corner picks
    beside its values in ``matrix``): the first corner of the nearest legal grid point of each point's
    cell, or the point's goal (``goals``, N x 2) where none is legal."""
    px, py, i, j, corners = _cells(departures, x, y)
    v = _gather(matrix, rows, i, j, corners, potential_of_row, picks)
    gap = np.hypot(px[:, None] - (i[:, None] + np.array([0, 1, 0, 1])), py[:, None] - (j[:, None] + np.array([0, 0, 1, 1])))
    order = np.argsort(gap, axis=1, kind="stable")  # as np.argsort of the four in first_corner
    legal = np.isfinite(np.take_along_axis(v, order, axis=1))
    pick = np.take_along_axis(corners, order, axis=1)[np.arange(len(x)), np.argmax(legal, axis=1)]
    out = route_corners(departures, pick, picks[rows, pick], goals)
    none = ~legal.any(axis=1)
    out[none] = goals[none]
    return out


class TourPotential:
    """Distance-to-go along a tour: to the next waypoint, plus the shortest legs of the rest of the tour.

    ``stage`` k means waypoints ``points[1..k]`` are done and ``points[k+1]`` is next.
    """

    def __init__(self, departures: Departures, points, later_legs: list[float], legs: list[GoalPotential] | None = None):
        """``later_legs``: the shortest lengths of the legs after the first (points[1] -> points[2], ...);
        ``legs``: the targets' potentials when already built (:meth:`GoalPotential.many`)."""
        if len(later_legs) != len(points) - 2:
            raise ValueError(f"{len(points)} points have {len(points) - 2} later legs, got {len(later_legs)}")
        self.legs = legs if legs is not None else [GoalPotential(departures, p) for p in points[1:]]
        # rest[k]: length of the legs after the one leading to points[k + 1]
        self.rest = np.zeros(len(later_legs) + 1)
        self.rest[:-1] = np.cumsum(later_legs[::-1])[::-1]

    def at(self, x: float, y: float, stage: int) -> float:
        return self.legs[stage].at(x, y) + float(self.rest[stage])

    def first_corner(self, x: float, y: float, stage: int) -> np.ndarray:
        return self.legs[stage].first_corner(x, y)
