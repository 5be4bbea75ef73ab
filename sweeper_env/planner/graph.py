"""Exact shortest paths with clearance: a tangent graph over the obstacles' inflated corners, and Dijkstra.

Inflating each obstacle by the clearance turns a convex polygon into the hull of radius-``clearance`` circles
at its vertices, and a disc of radius R into one of radius R + clearance. A shortest path is then taut:
straight segments tangent to those circles joined by arcs along them, so it is tangent-continuous and turns
on radius >= clearance. Starts and goals enter as *terminals*: a point (heading free) or a point on a
turning circle of a given direction (a start heading, or a tour's waypoint circle).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra

from sweeper_env import geometry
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


@dataclass
class _Nodes:
    """Node table: each node is a point on a circle, travelled in a direction."""

    circle: list = field(default_factory=list)
    angle: list = field(default_factory=list)
    direction: list = field(default_factory=list)
    point: list = field(default_factory=list)


class TangentGraph:
    """The scene's static tangent graph; :meth:`shortest` answers queries between terminals."""

    def __init__(self, scene: Scene):
        self.scene = scene
        centers, radii, owner = [], [], []
        for index, obstacle in enumerate(scene.obstacles):
            if hasattr(obstacle, "vertices"):
                centers.extend(obstacle.vertices)
                radii.extend([scene.clearance] * len(obstacle.vertices))
                owner.extend([index] * len(obstacle.vertices))
            else:
                centers.append(obstacle.center)
                radii.append(obstacle.radius + scene.clearance)
                owner.append(index)
        self.owner = np.array(owner, int)
        self.centers = np.array(centers, float).reshape(-1, 2)
        self.radii = np.array(radii, float)
        self._build()

    # -- static part ------------------------------------------------------------------------------------

    def _segments_ok(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        if len(a) == 0:
            return np.zeros(0, bool)
        ok = self.scene.inside_bounds(a) & self.scene.inside_bounds(b)
        c = self.scene.clearance
        ok &= geometry.min_clearance_segments(self.scene, a, b, c) >= c - TOL
        return ok

    def _arcs_ok(self, center, radius, start, sweep_signed) -> np.ndarray:
        if len(center) == 0:
            return np.zeros(0, bool)
        ok = geometry.arc_bounds_ok(center, radius, start, sweep_signed, self.scene.bounds)
        c = self.scene.clearance
        ok &= geometry.min_clearance_arcs(self.scene, center, radius, start, sweep_signed, c) >= c - TOL
        return ok

    def _tangents(self, ci, ri, di, cj, rj, dj):
        """Valid tangent lines between circle sets (broadcast arrays); returns (t_i, t_j, ok)."""
        ti, tj, _, ok = geometry.bitangents(ci, ri, di, cj, rj, dj)
        shape = ok.shape
        flat_ok = ok.reshape(-1).copy()
        idx = np.flatnonzero(flat_ok)
        flat_ok[idx] = self._segments_ok(ti.reshape(-1, 2)[idx], tj.reshape(-1, 2)[idx])
        return ti, tj, flat_ok.reshape(shape)

    def _build(self) -> None:
        n = len(self.radii)
        # A vertex buried inside another obstacle can carry no legal tangent point: drop it early.
        alive = np.ones(n, bool)
        if n:
            d = self.scene.obstacle_distances(self.centers)
            d[np.arange(n), self.owner] = np.inf
            alive = d.min(axis=1) > 0
        ids = np.flatnonzero(alive)
        I, J = np.meshgrid(ids, ids, indexing="ij")
        off = I != J
        I, J = I[off], J[off]
        seg_from, seg_to, seg_len = [], [], []
        nodes = _Nodes()
        for di in DIRECTIONS:
            for dj in DIRECTIONS:
                ti, tj, ok = self._tangents(
                    self.centers[I], self.radii[I], di, self.centers[J], self.radii[J], dj
                )
                for k in np.flatnonzero(ok):
                    a = self._add_node(nodes, I[k], di, ti[k])
                    b = self._add_node(nodes, J[k], dj, tj[k])
                    seg_from.append(a)
                    seg_to.append(b)
                    seg_len.append(float(np.hypot(*(tj[k] - ti[k]))))
        self.static_nodes = nodes
        self.static_segments = (np.array(seg_from, int), np.array(seg_to, int), np.array(seg_len, float))
        self.n_static_nodes = len(nodes.circle)
        self.static_arc_ok = None
        q = _Query(self, [], [])
        ok = np.zeros(self.n_static_nodes, bool)
        for node, good in q.arc_ok.items():
            ok[node] = good
        self.static_arc_ok = ok

    def _add_node(self, nodes: _Nodes, circle: int, direction: float, point: np.ndarray) -> int:
        c = self.centers[circle] if circle < len(self.radii) else None
        nodes.circle.append(int(circle))
        nodes.direction.append(float(direction))
        nodes.point.append(np.asarray(point, float))
        rel = point - c if c is not None else np.zeros(2)
        nodes.angle.append(float(np.arctan2(rel[1], rel[0])))
        return len(nodes.circle) - 1

    # -- queries ----------------------------------------------------------------------------------------

    def shortest(self, start, goal) -> tuple[float, Path | None]:
        """Shortest path between two terminals (lists of :class:`TerminalCircle`); (inf, None) if none."""
        lengths, paths = self.shortest_many([start], [goal], want_paths=True)
        return float(lengths[0, 0]), paths[0][0]

    def shortest_many(self, starts, goals, want_paths: bool = False):
        """Shortest lengths (len(starts), len(goals)) between every start and goal terminal.

        One Dijkstra per start terminal over one augmented graph; with ``want_paths`` also the paths.
        """
        q = _Query(self, starts, goals)
        dist, pred = dijkstra(q.matrix, directed=True, indices=q.start_super, return_predecessors=True)
        lengths = dist[:, q.goal_super]
        paths = None
        if want_paths:
            paths = [
                [q.path(pred[s], q.goal_super[g]) if np.isfinite(lengths[s, g]) else None for g in range(len(goals))]
                for s in range(len(starts))
            ]
        return lengths, paths


class _Query:
    """A static graph augmented with start and goal terminals, as a sparse matrix."""

    def __init__(self, graph: TangentGraph, starts, goals):
        self.g = graph
        n_static_circles = len(graph.radii)
        st = graph.static_nodes
        circle = list(st.circle)
        angle = list(st.angle)
        direction = list(st.direction)
        point = list(st.point)
        self.circle_center = [*graph.centers]
        self.circle_radius = [*graph.radii]
        rows, cols, weights = [graph.static_segments[0]], [graph.static_segments[1]], [graph.static_segments[2]]

        def add_node(c, a, d, p):
            circle.append(c)
            angle.append(a)
            direction.append(d)
            point.append(np.asarray(p, float))
            return len(circle) - 1

        def add_circle(tc: TerminalCircle):
            self.circle_center.append(tc.center)
            self.circle_radius.append(tc.radius)
            return len(self.circle_radius) - 1

        # Terminal circles: starts then goals.
        start_tc = [(s_idx, tc) for s_idx, group in enumerate(starts) for tc in group]
        goal_tc = [(g_idx, tc) for g_idx, group in enumerate(goals) for tc in group]
        s_circle = [add_circle(tc) for _, tc in start_tc]
        g_circle = [add_circle(tc) for _, tc in goal_tc]
        self.start_super = np.array([add_node(-1, 0.0, 0.0, np.zeros(2)) for _ in starts], int)
        self.goal_super = np.array([add_node(-1, 0.0, 0.0, np.zeros(2)) for _ in goals], int)
        s_anchor = [add_node(c, tc.angle, tc.direction, tc.point) for c, (_, tc) in zip(s_circle, start_tc)]
        g_anchor = [add_node(c, tc.angle, tc.direction, tc.point) for c, (_, tc) in zip(g_circle, goal_tc)]
        for (s_idx, _), node in zip(start_tc, s_anchor):
            rows.append([self.start_super[s_idx]]); cols.append([node]); weights.append([0.0])
        for (g_idx, _), node in zip(goal_tc, g_anchor):
            rows.append([node]); cols.append([self.goal_super[g_idx]]); weights.append([0.0])

        static_c = graph.centers
        static_r = graph.radii
        terminal_arcs = []  # (anchor node, other node, on start circle?) to join along a terminal circle

        def connect(c_from, r_from, d_from, c_to, r_to, d_to, from_circle, to_circle):
            """Tangents between two circle sets; returns added (from node, to node) lists."""
            ti, tj, ok = graph._tangents(c_from, r_from, d_from, c_to, r_to, d_to)
            out = []
            for idx in zip(*np.nonzero(ok)):
                fc, tcirc = from_circle[idx], to_circle[idx]
                a = add_node(fc, _angle(ti[idx], self.circle_center[fc]), float(np.broadcast_to(d_from, ok.shape)[idx]), ti[idx])
                b = add_node(tcirc, _angle(tj[idx], self.circle_center[tcirc]), float(np.broadcast_to(d_to, ok.shape)[idx]), tj[idx])
                rows.append([a]); cols.append([b]); weights.append([float(np.hypot(*(tj[idx] - ti[idx])))])
                out.append((a, b))
            return out

        n_s = len(start_tc)
        n_g = len(goal_tc)
        ids = np.arange(n_static_circles)
        if n_s:
            sc = np.array([tc.center for _, tc in start_tc]).reshape(-1, 1, 1, 2)
            sr = np.array([tc.radius for _, tc in start_tc]).reshape(-1, 1, 1)
            sd = np.array([tc.direction for _, tc in start_tc]).reshape(-1, 1, 1)
            s_circ = np.array(s_circle).reshape(-1, 1, 1)
            # start circles -> static circles, both arrival directions
            for a, b in connect(
                sc, sr, sd, static_c[None, :, None], static_r[None, :, None], DIRECTIONS[None, None, :],
                np.broadcast_to(s_circ, (n_s, n_static_circles, 2)), np.broadcast_to(ids[None, :, None], (n_s, n_static_circles, 2)),
            ):
                terminal_arcs.append((a, True))
        if n_g:
            gc = np.array([tc.center for _, tc in goal_tc]).reshape(1, -1, 1, 2)
            gr = np.array([tc.radius for _, tc in goal_tc]).reshape(1, -1, 1)
            gd = np.array([tc.direction for _, tc in goal_tc]).reshape(1, -1, 1)
            g_circ = np.array(g_circle).reshape(1, -1, 1)
            for a, b in connect(
                static_c[:, None, None], static_r[:, None, None], DIRECTIONS[None, None, :], gc, gr, gd,
                np.broadcast_to(ids[:, None, None], (n_static_circles, n_g, 2)), np.broadcast_to(g_circ, (n_static_circles, n_g, 2)),
            ):
                terminal_arcs.append((b, False))
        if n_s and n_g:
            for a, b in connect(
                sc[:, :, 0], sr[:, :, 0], sd[:, :, 0], gc[:, :, 0], gr[:, :, 0], gd[:, :, 0],
                np.broadcast_to(s_circ[:, :, 0], (n_s, n_g)), np.broadcast_to(g_circ[:, :, 0], (n_s, n_g)),
            ):
                terminal_arcs.append((a, True))
                terminal_arcs.append((b, False))

        self.circle = np.array(circle, int)
        self.angle = np.array(angle, float)
        self.direction = np.array(direction, float)
        self.point = np.array(point, float).reshape(-1, 2)
        n_nodes = len(circle)
        self.circle_center = np.array(self.circle_center, float).reshape(-1, 2)
        self.circle_radius = np.array(self.circle_radius, float)

        # Arcs along terminal circles: from the anchor to every departure, from every arrival to the anchor.
        anchor_of = {}
        for c, node in zip(s_circle, s_anchor):
            anchor_of[c] = node
        for c, node in zip(g_circle, g_anchor):
            anchor_of[c] = node
        arc_from, arc_to = [], []
        for node, on_start in terminal_arcs:
            anchor = anchor_of[self.circle[node]]  # a bare point (radius 0) joins at zero cost
            arc_from.append(anchor if on_start else node)
            arc_to.append(node if on_start else anchor)
        # Arcs along static circles: consecutive nodes of one circle and direction, in that direction.
        static_mask = (self.circle >= 0) & (self.circle < n_static_circles)
        sidx = np.flatnonzero(static_mask)
        key_angle = self.angle[sidx] * self.direction[sidx]  # sort in travel order
        order = sidx[np.lexsort((key_angle, self.direction[sidx], self.circle[sidx]))]
        grp_c, grp_d = self.circle[order], self.direction[order]
        nxt = np.roll(order, -1)
        same = (grp_c == np.roll(grp_c, -1)) & (grp_d == np.roll(grp_d, -1))
        # the last of each group wraps round to the group's first
        starts_of_group = np.flatnonzero(np.r_[True, (grp_c[1:] != grp_c[:-1]) | (grp_d[1:] != grp_d[:-1])])
        ends_of_group = np.r_[starts_of_group[1:] - 1, len(order) - 1]
        nxt = nxt.copy()
        nxt[ends_of_group] = order[starts_of_group]
        same[ends_of_group] = True
        single = starts_of_group == ends_of_group
        same[ends_of_group[single]] = False
        chain_from, chain_to = order[same], nxt[same]
        known = np.zeros(len(chain_from), bool)
        cached = graph.static_arc_ok
        if cached is not None and len(order):
            # A chain arc between static nodes was checked at build; an arc inside a checked static arc is
            # a part of it. Find each position's static predecessor (cyclic within its group).
            is_static = order < graph.n_static_nodes
            pos = np.arange(len(order))
            marks = np.where(is_static, pos, -1)
            before = np.maximum.accumulate(marks)
            group = np.cumsum(np.r_[True, (grp_c[1:] != grp_c[:-1]) | (grp_d[1:] != grp_d[:-1])]) - 1
            last_static = np.maximum.reduceat(marks, starts_of_group)
            before = np.where(before >= starts_of_group[group], before, last_static[group])
            prev_static = np.where(before >= 0, order[np.maximum(before, 0)], -1)[same]
            covered = (prev_static >= 0) & cached[np.maximum(prev_static, 0)]
            known = covered
        arc_from = np.array(arc_from + chain_from[known].tolist(), int)
        arc_to = np.array(arc_to + chain_to[known].tolist(), int)
        check_from = chain_from[~known]
        check_to = chain_to[~known]
        trusted = len(arc_from) - int(known.sum())  # terminal arcs come first and are checked below
        arc_from = np.r_[arc_from[:trusted], check_from, arc_from[trusted:]]
        arc_to = np.r_[arc_to[:trusted], check_to, arc_to[trusted:]]
        n_check = trusted + len(check_from)
        if len(arc_from):
            c = self.circle[arc_from]
            d = self.direction[arc_from]
            sw = geometry.sweep(self.angle[arc_from], self.angle[arc_to], d)
            radius = self.circle_radius[c]
            ok = np.ones(len(arc_from), bool)
            real = (radius > 0) & (np.arange(len(arc_from)) < n_check)
            ok[real] = graph._arcs_ok(self.circle_center[c[real]], radius[real], self.angle[arc_from[real]], (d * sw)[real])
            self.arc_ok = dict(zip(arc_from.tolist(), ok.tolist())) if cached is None else None
            rows.append(arc_from[ok]); cols.append(arc_to[ok]); weights.append((radius * sw)[ok])
        r = np.concatenate([np.asarray(x, int).reshape(-1) for x in rows])
        cc = np.concatenate([np.asarray(x, int).reshape(-1) for x in cols])
        w = np.concatenate([np.asarray(x, float).reshape(-1) for x in weights])
        # Parallel edges would be summed by the sparse constructor: keep the lightest of each.
        order = np.lexsort((w, cc, r))
        r, cc, w = r[order], cc[order], w[order]
        first = np.r_[True, (r[1:] != r[:-1]) | (cc[1:] != cc[:-1])]
        self.matrix = sp.csr_matrix((w[first], (r[first], cc[first])), shape=(n_nodes, n_nodes))

    def path(self, pred: np.ndarray, target: int) -> Path:
        nodes = []
        k = target
        while k >= 0:
            nodes.append(k)
            k = pred[k]
        nodes = [n for n in reversed(nodes) if self.circle[n] >= 0]
        pieces = []
        for a, b in zip(nodes, nodes[1:]):
            if self.circle[a] == self.circle[b]:
                r = self.circle_radius[self.circle[a]]
                if r > 0:
                    d = self.direction[a]
                    sw = float(geometry.sweep(self.angle[a], self.angle[b], d))
                    pieces.append(Arc(self.circle_center[self.circle[a]], float(r), float(self.angle[a]), d * sw))
            else:
                pieces.append(Line(self.point[a], self.point[b]))
        return Path.of(pieces).merged()


def _angle(p: np.ndarray, c: np.ndarray) -> float:
    return float(np.arctan2(p[1] - c[1], p[0] - c[0]))


__all__ = ["TangentGraph", "TerminalCircle", "point_terminal", "pose_terminal"]
