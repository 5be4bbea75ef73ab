"""Exact shortest paths with clearance: a tangent graph over the obstacles' inflated corners, and Dijkstra.

Inflating each obstacle by the clearance turns a convex polygon into the hull of radius-``clearance`` circles
at its vertices, and a disc of radius R into one of radius R + clearance. A shortest path is then taut:
straight segments tangent to those circles joined by arcs along them, so it is tangent-continuous and turns
on radius >= clearance. Starts and goals enter as *terminals*: a point (heading free) or a point on a
turning circle of a given direction (a start heading, or a tour's waypoint circle).
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass
from typing import Iterator

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra

from sweeper_env import geometry
from sweeper_env.planner.cull import cone_candidates, raster_for
from sweeper_env.planner.path import Arc, Line, Path
from sweeper_env.scene import Scene

TOL = 1e-9
DIRECTIONS = np.array([1.0, -1.0])


@dataclass(frozen=True)
class TerminalCircle:
    """A circle a path starts or ends on: ``radius`` 0 is the bare point; ``angle`` locates the point on it."""

    center: np.ndarray
    radius: float
    direction: float
    angle: float

    @property
    def point(self) -> np.ndarray:
        return self.center + self.radius * geometry.unit(self.angle)


def point_terminal(point: np.ndarray) -> list[TerminalCircle]:
    return [TerminalCircle(np.asarray(point, float), 0.0, 1.0, 0.0)]


def pose_terminal(point: np.ndarray, heading_rad: float, radius: float, start: bool = True) -> list[TerminalCircle]:
    """Both turning circles (left, ccw; right, cw) tangent to ``heading_rad`` at ``point``.

    The same pair serves an end pose: a path ending there arrives along either circle with that heading.
    """
    point = np.asarray(point, float)
    out = []
    for d in (1.0, -1.0):
        normal = geometry.unit(heading_rad + d * np.pi / 2)
        center = point + radius * normal
        out.append(TerminalCircle(center, radius, d, float(np.arctan2(*(point - center)[::-1]))))
    return out


class TangentGraph:
    """The scene's static tangent graph; :meth:`shortest` answers queries between terminals.

    The build checks exactly only the candidates :mod:`~sweeper_env.planner.cull` cannot rule out (the
    common tangents the normal cones allow, not blocked on the occlusion raster): the same graph as checking
    every pair of circles, at a cost that grows gently with the number of obstacles.
    """

    #: Augmented graphs kept (:meth:`query`): an episode's yardstick asks its shortest path, then its fastest.
    QUERIES_KEPT = 2

    def __init__(self, scene: Scene):
        self.scene = scene
        self._queries: OrderedDict = OrderedDict()
        centers, radii, owner, cone_start, cone_width = [], [], [], [], []
        for index, obstacle in enumerate(scene.obstacles):
            c, r, start, width = obstacle.clearance_circles(scene.clearance)
            centers.append(c)
            radii.append(r)
            owner.append(np.full(len(r), index))
            cone_start.append(start)
            cone_width.append(width)
        centers = np.concatenate(centers) if centers else np.zeros((0, 2))
        radii, owner, cone_start, cone_width = (np.concatenate(x) if x else np.zeros(0) for x in (radii, owner, cone_start, cone_width))
        self.cone_start = np.array(cone_start, float)
        self.cone_width = np.array(cone_width, float)
        self.owner = np.array(owner, int)
        self.centers = np.array(centers, float).reshape(-1, 2)
        self.radii = np.array(radii, float)
        self.raster = raster_for(scene)
        self._build()

    # -- checks -----------------------------------------------------------------------------------------

    def _segments_ok(self, a: np.ndarray, b: np.ndarray, cull: bool = True) -> np.ndarray:
        if len(a) == 0:
            return np.zeros(0, bool)
        ok = self.scene.inside_bounds(a) & self.scene.inside_bounds(b)
        if cull and self.raster is not None:
            ok[ok] = ~self.raster.blocked(a[ok], b[ok])
        c = self.scene.clearance
        ok[ok] = geometry.min_clearance_segments(self.scene, a[ok], b[ok], c) >= c - TOL
        return ok

    def _arcs_ok(self, center, radius, start, sweep_signed) -> np.ndarray:
        if len(center) == 0:
            return np.zeros(0, bool)
        ok = geometry.arc_bounds_ok(center, radius, start, sweep_signed, self.scene.bounds)
        c = self.scene.clearance
        ok &= geometry.min_clearance_arcs(self.scene, center, radius, start, sweep_signed, c) >= c - TOL
        return ok

    def _tangents(self, centers, radii, cf, df, ct, dt, cull: bool = True):
        """Legal tangent lines for flat candidate lists (from circle, direction, to circle, direction).

        Returns the kept candidates' index and their tangent points on both circles. ``cull=False`` skips the
        occlusion raster, for candidates it has seen already.
        """
        t1, t2, _, ok = geometry.bitangents(centers[cf], radii[cf], df, centers[ct], radii[ct], dt)
        # A tangent point outside its vertex's normal cone is inside the margin: drop it before the exact check.
        for circ, t in ((cf, t1), (ct, t2)):
            static = circ < len(self.radii)
            sc = circ[static]
            rel = t[static] - self.centers[sc]
            off = np.mod(np.arctan2(rel[:, 1], rel[:, 0]) - self.cone_start[sc], 2 * np.pi)
            ok[static] &= (off <= self.cone_width[sc] + 1e-9) | (off >= 2 * np.pi - 1e-9)
        keep = np.flatnonzero(ok)
        keep = keep[self._segments_ok(t1[keep], t2[keep], cull)]
        return keep, t1[keep], t2[keep]

    # -- static part ------------------------------------------------------------------------------------

    def _alive(self) -> np.ndarray:
        """Circles whose centre is in or on no obstacle but its own: a buried vertex has no legal tangent point."""
        point, obstacle = geometry.points_in_obstacles(self.scene, self.centers)
        alive = np.ones(len(self.radii), bool)
        alive[point[obstacle != self.owner[point]]] = False
        return alive

    def _candidates(self, ids: np.ndarray) -> tuple[np.ndarray, ...]:
        """Bitangent candidates (cf, df, ct, dt) between circles ``ids`` that may be legal.

        Those the normal cones allow and no sampled point puts inside a margin, both ways along each line, in
        the all-pairs order (direction combination, from circle, to circle) so nodes number as they always did.
        """
        cf, df, ct, dt, t1, t2 = cone_candidates(self.centers, self.radii, self.cone_start, self.cone_width, ids)
        if self.raster is not None:
            # Lines leaving the bounds are the exact test's to reject; the raster only samples inside them.
            inside = self.scene.inside_bounds(t1) & self.scene.inside_bounds(t2)
            blocked = np.zeros(len(cf), bool)
            blocked[inside] = self.raster.blocked(t1[inside], t2[inside])
            cf, df, ct, dt = cf[~blocked], df[~blocked], ct[~blocked], dt[~blocked]
        cf, df, ct, dt = np.r_[cf, ct], np.r_[df, -dt], np.r_[ct, cf], np.r_[dt, -df]
        order = np.lexsort((ct, cf, 2 * (df < 0) + (dt < 0)))
        return cf[order], df[order], ct[order], dt[order]

    def _build(self) -> None:
        cf, df, ct, dt = self._candidates(np.flatnonzero(self._alive()))
        keep, t1, t2 = self._tangents(self.centers, self.radii, cf, df, ct, dt, cull=False)
        m = len(keep)
        circle = np.r_[cf[keep], ct[keep]]
        point = np.concatenate([t1, t2]).reshape(-1, 2)
        rel = point - self.centers[circle]
        self.static_nodes = (circle, np.arctan2(rel[:, 1], rel[:, 0]), np.r_[df[keep], dt[keep]], point)
        self.static_segments = (np.arange(m), m + np.arange(m), np.hypot(*(t2 - t1).T) if m else np.zeros(0))
        self.n_static_nodes = 2 * m
        self.static_arc_ok = None
        q = GraphQuery(self, [], [])
        self.static_arc_ok = q.static_chain_ok
        #: the static graph alone as a sparse matrix (node to node lengths), as built
        self.static_matrix = q.matrix

    # -- queries ----------------------------------------------------------------------------------------

    def query(self, starts, goals) -> "GraphQuery":
        """The graph augmented with these start and goal terminals (lists of lists of
        :class:`TerminalCircle`). The last :data:`QUERIES_KEPT` are kept: the shortest path of an episode and
        then its fastest path (which enumerates the routes of the same augmented graph) build it once."""
        key = (_terminals_key(starts), _terminals_key(goals))
        q = self._queries.get(key)
        if q is None:
            q = self._queries[key] = GraphQuery(self, starts, goals)
            while len(self._queries) > self.QUERIES_KEPT:
                self._queries.popitem(last=False)
        else:
            self._queries.move_to_end(key)
        return q

    def __getstate__(self):
        state = dict(self.__dict__)
        state.pop("_queries", None)  # a copy of the planner builds its own
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._queries = OrderedDict()

    def shortest(self, start, goal) -> tuple[float, Path | None]:
        """Shortest path between two terminals (lists of :class:`TerminalCircle`); (inf, None) if none."""
        lengths, paths = self.shortest_many([start], [goal], want_paths=True)
        return float(lengths[0, 0]), paths[0][0]

    def shortest_many(self, starts, goals, want_paths: bool = False):
        """Shortest lengths (len(starts), len(goals)) between every start and goal terminal.

        One Dijkstra per start terminal over one augmented graph; with ``want_paths`` also the paths.
        """
        q = self.query(starts, goals)
        dist, pred = dijkstra(q.matrix, directed=True, indices=q.start_super, return_predecessors=True)
        lengths = dist[:, q.goal_super]
        paths = None
        if want_paths:
            paths = [
                [q.path(pred[s], q.goal_super[g]) if np.isfinite(lengths[s, g]) else None for g in range(len(goals))]
                for s in range(len(starts))
            ]
        return lengths, paths


def _terminals_key(groups) -> tuple:
    """A value equal for equal terminal lists (their circles' numbers, exactly)."""
    return tuple(tuple((tc.center.tobytes(), tc.radius, tc.direction, tc.angle) for tc in group) for group in groups)


class GraphQuery:
    """The static graph augmented with start and goal terminals, as a sparse matrix.

    Nodes are points on circles, travelled in a direction: the static nodes first, then one super node per
    start and goal terminal, the terminal circles' anchor points, then the new tangent points.
    """

    def __init__(self, graph: TangentGraph, starts, goals):
        n_sc = len(graph.radii)
        s_tc = [(k, tc) for k, group in enumerate(starts) for tc in group]
        g_tc = [(k, tc) for k, group in enumerate(goals) for tc in group]
        n_s, n_g = len(s_tc), len(g_tc)
        terms = [tc for _, tc in s_tc] + [tc for _, tc in g_tc]
        self.circle_center = np.concatenate([graph.centers, np.array([t.center for t in terms]).reshape(-1, 2)])
        self.circle_radius = np.concatenate([graph.radii, np.array([t.radius for t in terms], float)])
        s_circ = n_sc + np.arange(n_s)
        g_circ = n_sc + n_s + np.arange(n_g)

        st_circle, st_angle, st_dir, st_point = graph.static_nodes
        n0 = graph.n_static_nodes
        self.start_super = n0 + np.arange(len(starts))
        self.goal_super = n0 + len(starts) + np.arange(len(goals))
        base = n0 + len(starts) + len(goals)
        anchors = base + np.arange(n_s + n_g)  # anchor node of terminal circle n_sc + i
        anchor_of = np.full(len(self.circle_radius), -1)
        anchor_of[n_sc:] = anchors
        tdir = np.array([t.direction for t in terms], float)
        tang = np.array([t.angle for t in terms], float)
        tpoint = np.array([t.point for t in terms]).reshape(-1, 2)

        # Candidate tangents: start circles -> static, static -> goal circles, start -> goal circles.
        sc_ids = np.arange(n_sc)
        cand = []
        if n_s:
            a, b, dd = np.meshgrid(s_circ, sc_ids, DIRECTIONS, indexing="ij")
            cand.append((a.ravel(), self._dir(a.ravel(), tdir, n_sc), b.ravel(), dd.ravel()))
        if n_g:
            a, dd, b = np.meshgrid(sc_ids, DIRECTIONS, g_circ, indexing="ij")
            cand.append((a.ravel(), dd.ravel(), b.ravel(), self._dir(b.ravel(), tdir, n_sc)))
        if n_s and n_g:
            a, b = np.meshgrid(s_circ, g_circ, indexing="ij")
            cand.append((a.ravel(), self._dir(a.ravel(), tdir, n_sc), b.ravel(), self._dir(b.ravel(), tdir, n_sc)))
        if cand:
            cf, df, ct, dt = (np.concatenate(x) for x in zip(*cand))
            keep, t1, t2 = graph._tangents(self.circle_center, self.circle_radius, cf, df, ct, dt)
            cf, df, ct, dt = cf[keep], df[keep], ct[keep], dt[keep]
        else:
            cf = ct = np.zeros(0, int)
            df = dt = np.zeros(0)
            t1 = t2 = np.zeros((0, 2))
        m = len(cf)
        first_new = base + n_s + n_g
        from_node = first_new + np.arange(m)
        to_node = first_new + m + np.arange(m)

        # Node table.
        new_circle = np.concatenate([cf, ct])
        new_point = np.concatenate([t1, t2]).reshape(-1, 2)
        rel = new_point - self.circle_center[new_circle]
        self.circle = np.concatenate([st_circle, np.full(len(starts) + len(goals), -1), n_sc + np.arange(n_s + n_g), new_circle])
        self.angle = np.concatenate([st_angle, np.zeros(len(starts) + len(goals)), tang, np.arctan2(rel[:, 1], rel[:, 0])])
        self.direction = np.concatenate([st_dir, np.zeros(len(starts) + len(goals)), tdir, df, dt])
        self.point = np.concatenate([st_point.reshape(-1, 2), np.zeros((len(starts) + len(goals), 2)), tpoint, new_point])
        n_nodes = len(self.circle)

        rows = [graph.static_segments[0], from_node]
        cols = [graph.static_segments[1], to_node]
        weights = [graph.static_segments[2], np.hypot(*(t2 - t1).T) if m else np.zeros(0)]
        # Super nodes join their terminals' anchors at no cost.
        rows += [self.start_super[[k for k, _ in s_tc]], anchors[n_s:]]
        cols += [anchors[:n_s], self.goal_super[[k for k, _ in g_tc]]]
        weights += [np.zeros(n_s), np.zeros(n_g)]

        # Arcs along terminal circles: anchor -> each departure, each arrival -> anchor (a bare point: 0).
        leaves = cf >= n_sc
        arrives = ct >= n_sc + n_s
        arc_from = np.concatenate([anchor_of[cf[leaves]], to_node[arrives]])
        arc_to = np.concatenate([from_node[leaves], anchor_of[ct[arrives]]])
        n_terminal_arcs = len(arc_from)

        # Arcs along static circles: consecutive nodes of one circle and direction, in travel order.
        sidx = np.flatnonzero((self.circle >= 0) & (self.circle < n_sc))
        order = sidx[np.lexsort((self.angle[sidx] * self.direction[sidx], self.direction[sidx], self.circle[sidx]))]
        grp_c, grp_d = self.circle[order], self.direction[order]
        new_group = np.ones(len(order), bool)
        new_group[1:] = (grp_c[1:] != grp_c[:-1]) | (grp_d[1:] != grp_d[:-1])
        starts_of_group = np.flatnonzero(new_group)
        ends_of_group = np.append(starts_of_group[1:] - 1, len(order) - 1) if len(order) else np.zeros(0, int)
        nxt = np.roll(order, -1)
        nxt[ends_of_group] = order[starts_of_group]  # the last of each group wraps round to its first
        has_next = np.ones(len(order), bool)
        has_next[ends_of_group[starts_of_group == ends_of_group]] = False  # a lone node has no arc
        chain_from, chain_to = order[has_next], nxt[has_next]
        known = np.zeros(len(chain_from), bool)
        cached = graph.static_arc_ok
        if cached is not None and len(cached) and len(order):
            # A chain arc between static nodes was checked at build; an arc inside a checked static arc is
            # a part of it. Find each position's static predecessor (cyclic within its group).
            marks = np.where(order < n0, np.arange(len(order)), -1)
            before = np.maximum.accumulate(marks)
            group = np.cumsum(new_group) - 1
            last_static = np.maximum.reduceat(marks, starts_of_group)
            before = np.where(before >= starts_of_group[group], before, last_static[group])
            prev_static = np.where(before >= 0, order[np.maximum(before, 0)], -1)[has_next]
            known = (prev_static >= 0) & cached[np.maximum(prev_static, 0)]
        arc_from = np.concatenate([arc_from, chain_from[~known], chain_from[known]]).astype(int)
        arc_to = np.concatenate([arc_to, chain_to[~known], chain_to[known]]).astype(int)
        n_check = n_terminal_arcs + int((~known).sum())
        c = self.circle[arc_from]
        d = self.direction[arc_from]
        sw = geometry.sweep(self.angle[arc_from], self.angle[arc_to], d)
        radius = self.circle_radius[c]
        ok = np.ones(len(arc_from), bool)
        check = (radius > 0) & (np.arange(len(arc_from)) < n_check)
        ok[check] = graph._arcs_ok(self.circle_center[c[check]], radius[check], self.angle[arc_from[check]], (d * sw)[check])
        if cached is None:  # building: remember each static node's outgoing chain arc
            self.static_chain_ok = np.zeros(n0, bool)
            chain_part = slice(n_terminal_arcs, None)
            self.static_chain_ok[arc_from[chain_part]] = ok[chain_part]
        rows.append(arc_from[ok]); cols.append(arc_to[ok]); weights.append((radius * sw)[ok])

        # Turn-turn paths from a start pose straight onto a circle through a point goal (the CC case of
        # bounded-curvature paths to a point: the goal inside or near a start turning circle).
        self.special: dict[tuple[int, int], list] = {}
        for i, (_, tc) in enumerate(s_tc):
            if tc.radius <= 0:
                continue
            for j, (_, gc) in enumerate(g_tc):
                if gc.radius > 0:
                    continue
                for length, pieces in _turn_turn(graph, tc, gc.point):
                    key = (int(anchors[i]), int(anchors[n_s + j]))
                    if key not in self.special or length < self.special[key][0]:
                        self.special[key] = (length, pieces)
        for (u, v), (length, _) in self.special.items():
            rows.append(np.array([u])); cols.append(np.array([v])); weights.append(np.array([length]))

        r = np.concatenate(rows).astype(int)
        cc = np.concatenate(cols).astype(int)
        w = np.concatenate(weights).astype(float)
        # Parallel edges would be summed by the sparse constructor: keep the lightest of each.
        o = np.lexsort((w, cc, r))
        r, cc, w = r[o], cc[o], w[o]
        first = np.ones(len(r), bool)
        first[1:] = (r[1:] != r[:-1]) | (cc[1:] != cc[:-1])
        self.matrix = sp.csr_matrix((w[first], (r[first], cc[first])), shape=(n_nodes, n_nodes))

    @staticmethod
    def _dir(circles, tdir, n_sc):
        return tdir[circles - n_sc]

    def nodes(self, pred: np.ndarray, target: int) -> list[int]:
        """The node sequence Dijkstra's predecessors give for ``target`` (super nodes included)."""
        nodes = []
        k = target
        while k >= 0:
            nodes.append(int(k))
            k = pred[k]
        return nodes[::-1]

    def path(self, pred: np.ndarray, target: int) -> Path:
        return self.path_of(self.nodes(pred, target))

    def path_of(self, nodes: list[int]) -> Path:
        """The path along a node sequence: arcs between nodes of one circle, tangent lines between circles."""
        nodes = [n for n in nodes if self.circle[n] >= 0]
        pieces = []
        for a, b in zip(nodes, nodes[1:]):
            if (a, b) in self.special:
                pieces.extend(self.special[(a, b)][1])
            elif self.circle[a] == self.circle[b]:
                r = self.circle_radius[self.circle[a]]
                if r > 0:
                    d = self.direction[a]
                    sw = float(geometry.sweep(self.angle[a], self.angle[b], d))
                    pieces.append(Arc(self.circle_center[self.circle[a]], float(r), float(self.angle[a]), d * sw))
            else:
                pieces.append(Line(self.point[a], self.point[b]))
        return Path.of(pieces).merged()

    def routes(self, start: int, goal: int, bound) -> "Iterator[tuple[float, list[int]]]":
        """Node paths from super node ``start`` to ``goal`` in order of length, while shorter than ``bound()``.

        The shortest comes first. Two Dijkstras (from the start, and to the goal) give every edge's best
        length through it; if no edge off the shortest path can be on a path shorter than the bound, the
        shortest is the only route and the search ends there. Otherwise Yen's algorithm enumerates the
        node paths of the subgraph that can be (nodes whose best path through them is under the bound).
        """
        to = dijkstra(self.matrix, directed=True, indices=start, return_predecessors=True)
        d_from, pred = to
        if not np.isfinite(d_from[goal]):
            return
        first = self.nodes(pred, goal)
        yield float(d_from[goal]), first
        d_to = dijkstra(self.matrix.T.tocsr(), directed=True, indices=goal)
        coo = self.matrix.tocoo()
        through = d_from[coo.row] + coo.data + d_to[coo.col]
        on_first = set(zip(first, first[1:]))
        off = [(u, v) for u, v, t in zip(coo.row[through < bound()], coo.col[through < bound()], through[through < bound()])
               if (u, v) not in on_first]
        if not off:
            return
        keep = np.flatnonzero(d_from + d_to < bound())
        yield from _yen(self.matrix, keep, start, goal, first, bound)


def _yen(matrix, keep: np.ndarray, start: int, goal: int, first: list[int], bound):
    """Yen's k shortest simple paths on the subgraph of nodes ``keep``, after ``first``; ends at ``bound()``."""
    import heapq

    index = np.full(matrix.shape[0], -1)
    index[keep] = np.arange(len(keep))
    coo = matrix[keep][:, keep].tocoo()
    rows, cols, weights = coo.row, coo.col, coo.data
    weight = dict(zip(zip(rows.tolist(), cols.tolist()), weights.tolist()))
    n = len(keep)
    found = [[int(index[k]) for k in first]]
    seen = {tuple(found[0])}
    heap: list = []
    g = int(index[goal])
    while True:
        last = found[-1]
        for i in range(len(last) - 1):
            spur, root = last[i], last[: i + 1]
            blocked = np.zeros(n, bool)
            blocked[root[:-1]] = True
            cut = {(p[i], p[i + 1]) for p in found if p[: i + 1] == root and len(p) > i + 1}
            ok = ~blocked[rows] & ~blocked[cols]
            if cut:
                ok &= ~np.array([(a, b) in cut for a, b in zip(rows.tolist(), cols.tolist())])
            m = sp.csr_matrix((weights[ok], (rows[ok], cols[ok])), shape=(n, n))
            dist, pred = dijkstra(m, directed=True, indices=spur, return_predecessors=True)
            if not np.isfinite(dist[g]):
                continue
            tail, k = [], g
            while k != spur:
                tail.append(int(k))
                k = pred[k]
            candidate = root + tail[::-1]
            if tuple(candidate) not in seen:
                seen.add(tuple(candidate))
                length = sum(weight[(a, b)] for a, b in zip(root, root[1:])) + float(dist[g])
                heapq.heappush(heap, (length, candidate))
        if not heap:
            return
        length, path = heapq.heappop(heap)
        if length >= bound():
            return
        found.append(path)
        yield float(length), [int(keep[k]) for k in path]


def _turn_turn(graph: "TangentGraph", tc: TerminalCircle, goal: np.ndarray) -> list[tuple[float, list]]:
    """Legal paths along start circle ``tc`` and then a circle of the same radius turning the other way
    through ``goal`` (externally tangent to the first): [(length, [Arc, Arc])]."""
    r, c1, d = tc.radius, tc.center, tc.direction
    delta = goal - c1
    dist = float(np.hypot(*delta))
    if not r <= dist <= 3 * r or dist == 0:
        return []
    a = (3 * r * r + dist * dist) / (2 * dist)  # |c2 - c1| = 2r and |c2 - goal| = r
    h = math.sqrt(max(4 * r * r - a * a, 0.0))
    e = delta / dist
    e_perp = np.array([-e[1], e[0]])
    out = []
    for sign in (1.0, -1.0):
        c2 = c1 + a * e + sign * h * e_perp
        switch = math.atan2(c2[1] - c1[1], c2[0] - c1[0])
        sw1 = float(geometry.sweep(tc.angle, switch, d))
        end = math.atan2(goal[1] - c2[1], goal[0] - c2[0])
        sw2 = float(geometry.sweep(switch + math.pi, end, -d))
        ok = graph._arcs_ok(np.array([c1, c2]), np.array([r, r]), np.array([tc.angle, switch + math.pi]),
                            np.array([d * sw1, -d * sw2]))
        if ok.all():
            out.append((r * (sw1 + sw2), [Arc(c1, r, tc.angle, d * sw1), Arc(c2, r, switch + math.pi, -d * sw2)]))
    return out


__all__ = ["GraphQuery", "TangentGraph", "TerminalCircle", "point_terminal", "pose_terminal"]
