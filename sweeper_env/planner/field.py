"""Exact distance-to-go: the shortest-path length (heading free) from any points to a goal.

:class:`GoalDistances` answers exactly for many points at once: from each point, the best of the direct
segment and the tangents to every inflated corner, each continued along the tangent graph by the node's
distance from a reverse Dijkstra. It is the reference the cheap shaping potentials of
:mod:`sweeper_env.planner.potential` are tested against.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse.csgraph import dijkstra

from sweeper_env import geometry
from sweeper_env.planner.graph import TOL, DIRECTIONS, TangentGraph, GraphQuery, point_terminal


def checked_points(scene, points) -> np.ndarray:
    """``points`` as an (N, 2) float array; a ValueError naming the first that is not finite or lies outside
    the scene's bounds (a distance there would be a number for a place the robot cannot be)."""
    p = np.asarray(points, float).reshape(-1, 2)
    bad = ~np.isfinite(p).all(axis=1) | ~scene.inside_bounds(np.nan_to_num(p, nan=np.inf))
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise ValueError(f"point {k} {tuple(p[k].tolist())} is {'not finite' if not np.isfinite(p[k]).all() else 'outside the bounds ' + str(scene.bounds)}")
    return p


class GoalDistances:
    """Exact shortest lengths from arbitrary points to one ``goal`` (heading free at both ends)."""

    def __init__(self, graph: TangentGraph, goal: np.ndarray):
        self.graph = graph
        self.scene = graph.scene
        self.goal = np.asarray(goal, float)
        q = GraphQuery(graph, [], [point_terminal(self.goal)])
        to_goal = dijkstra(q.matrix.T.tocsr(), directed=True, indices=q.goal_super[0])
        n_circles = len(graph.radii)
        on_static = (q.circle >= 0) & (q.circle < n_circles)
        idx = np.flatnonzero(on_static)
        # Per (circle, direction): nodes sorted in travel order, with their distance to the goal.
        key = q.angle[idx] * q.direction[idx]
        order = idx[np.lexsort((key, q.direction[idx], q.circle[idx]))]
        self.node_group = q.circle[order] * 2 + (q.direction[order] < 0)
        self.node_key = np.mod(q.angle[order] * q.direction[order], 2 * np.pi)
        self.node_dist = to_goal[order]
        # Re-sort by (group, key in [0, 2 pi)) for searchsorted.
        resort = np.lexsort((self.node_key, self.node_group))
        self.node_group, self.node_key = self.node_group[resort], self.node_key[resort]
        self.node_dist = self.node_dist[resort]
        order = order[resort]
        # Arc validity between consecutive nodes, from the query's chain arcs that made it into the graph.
        m = q.matrix.tocsr()
        n_groups = 2 * n_circles
        bounds = np.searchsorted(self.node_group, np.arange(n_groups + 1))
        self.group_start, self.group_end = bounds[:-1], bounds[1:]
        nxt = np.arange(len(order)) + 1
        last = self.group_end[self.node_group] - 1
        nxt[np.arange(len(order)) == last] = self.group_start[self.node_group[np.arange(len(order)) == last]]
        rows = np.repeat(np.arange(m.shape[0]), np.diff(m.indptr))
        edges = rows.astype(np.int64) * m.shape[0] + m.indices
        self.next_ok = np.isin(order.astype(np.int64) * m.shape[0] + order[nxt], edges)

    def at(self, x: float, y: float) -> float:
        return float(self(np.array([[x, y]]))[0])

    def __call__(self, points: np.ndarray) -> np.ndarray:
        """Exact distance-to-go (N,) for points (N, 2); ``inf`` where a point has no legal path. A point that
        is not finite or lies outside the bounds is a ValueError naming it."""
        p = checked_points(self.scene, points)
        g = self.graph
        n = len(p)
        # Candidate 0: straight to the goal. Candidates 1..: tangent to circle c, direction d.
        c = np.repeat(np.arange(len(g.radii)), 2)
        d = np.tile(DIRECTIONS, len(g.radii))
        t_from, t_to, _, ok = geometry.bitangents(
            p[:, None], 0.0, 1.0, g.centers[c][None], g.radii[c][None], d[None]
        )
        rel = t_to - g.centers[c][None]
        ang = np.arctan2(rel[..., 1], rel[..., 0])
        key = np.mod(ang * d[None], 2 * np.pi)
        group = (c * 2 + (d < 0))[None].repeat(n, 0)
        gs, ge = self.group_start[group], self.group_end[group]
        has = ge > gs
        # first node at or after the arrival key within the group (cyclic)
        pos = np.searchsorted(self.node_group * 10.0 + self.node_key, (group * 10.0 + key).ravel()).reshape(key.shape)
        pos = np.where(pos >= ge, gs, pos)
        prev = np.where(pos == gs, ge - 1, pos - 1)
        pos_c = np.clip(pos, 0, max(len(self.node_key) - 1, 0))
        prev_c = np.clip(prev, 0, max(len(self.node_key) - 1, 0))
        value = np.full(key.shape, np.inf)
        sweep = np.zeros(key.shape)
        trusted = np.zeros(key.shape, bool)
        if len(self.node_key):
            sweep = np.mod(self.node_key[pos_c] - key, 2 * np.pi)
            usable = ok & has
            # inside a chain arc known to be legal the piece of arc is legal; elsewhere check it if chosen
            trusted = self.next_ok[prev_c]
            length = np.hypot(*(t_to - p[:, None]).transpose(2, 0, 1)) + sweep * g.radii[c][None]
            value = np.where(usable, length + self.node_dist[pos_c], np.inf)
        direct = np.hypot(*(self.goal - p).T)
        cand_value = np.concatenate([direct[:, None], value], axis=1)
        cand_end = np.concatenate([np.broadcast_to(self.goal, (n, 1, 2)), t_to], axis=1)
        cand_trusted = np.concatenate([np.ones((n, 1), bool), trusted], axis=1)
        cand_angle = np.concatenate([np.zeros((n, 1)), ang], axis=1)
        cand_sweep = np.concatenate([np.zeros((n, 1)), sweep * d[None]], axis=1)
        cand_circle = np.r_[0, c]
        out = np.full(n, np.inf)
        todo = np.arange(n)
        clearance = self.scene.clearance
        # One point (a step of the env): check the 6 cheapest candidates at once, usually the answer is
        # among them. Many points: cheapest first, one by one, as more segment tests cost more than the
        # loop overhead they save.
        batch = min(6, cand_value.shape[1]) if n <= 4 else 1
        while len(todo):
            # check the `batch` cheapest candidates of every unresolved point at once
            vals = cand_value[todo]
            k = np.argpartition(vals, batch - 1, axis=1)[:, :batch]
            k = np.take_along_axis(k, np.argsort(np.take_along_axis(vals, k, 1), axis=1), 1)
            best = np.take_along_axis(vals, k, 1)
            live = np.isfinite(best[:, 0])
            todo, k, best = todo[live], k[live], best[live]
            if not len(todo):
                break
            rows = np.repeat(todo, batch)
            kk = k.ravel()
            ends = cand_end[rows, kk]
            clear = np.isfinite(best.ravel())
            clear &= geometry.min_clearance_segments(self.scene, p[rows], ends, clearance) >= clearance - TOL
            clear &= self.scene.inside_bounds(ends)
            check = np.flatnonzero(clear & ~cand_trusted[rows, kk])
            if len(check):
                i, kc = rows[check], kk[check]
                circ = cand_circle[kc]
                ctr, rad = g.centers[circ], g.radii[circ]
                a0, sw = cand_angle[i, kc], cand_sweep[i, kc]
                arc_ok = geometry.min_clearance_arcs(self.scene, ctr, rad, a0, sw, clearance) >= clearance - TOL
                arc_ok &= geometry.arc_bounds_ok(ctr, rad, a0, sw, self.scene.bounds)
                clear[check] = arc_ok
            clear = clear.reshape(-1, batch)
            found = clear.any(axis=1)
            first = np.argmax(clear, axis=1)
            out[todo[found]] = best[found, first[found]]
            miss = ~found
            cand_value[np.repeat(todo[miss], batch), k[miss].ravel()] = np.inf
            todo = todo[miss]
        return out
