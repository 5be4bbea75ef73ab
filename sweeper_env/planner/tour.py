"""Smooth tours: the shortest tangent-continuous path through waypoints in order.

At every intermediate waypoint the path runs along a turning circle of the minimum radius through it. Where
that circle sits (its centre's angle about the waypoint, and its direction) is chosen by dynamic programming
over a ring of candidates per waypoint, then refined by zooming in on the best angles.
"""

from __future__ import annotations

import numpy as np

from sweeper_env import geometry
from sweeper_env.planner.graph import TangentGraph, TerminalCircle, point_terminal, pose_terminal
from sweeper_env.planner.path import Path, concatenate


def waypoint_circle(point: np.ndarray, radius: float, center_angle: float, direction: float) -> list[TerminalCircle]:
    """The circle of ``radius`` through ``point`` whose centre lies at ``center_angle`` seen from the point."""
    center = point + radius * geometry.unit(center_angle)
    return [TerminalCircle(center, radius, direction, float(center_angle + np.pi))]


def smooth_tour(
    graph: TangentGraph,
    points: list[np.ndarray],
    start_heading: float | None = None,
    ring: int = 24,
    zoom_rounds: int = 7,
    zoom_samples: int = 9,
) -> tuple[float, Path | None, list[tuple[float, float]]]:
    """Shortest smooth path from ``points[0]`` through the others in order.

    Returns (length, path, [(centre angle, direction) per intermediate waypoint]); (inf, None, []) if the
    waypoints cannot be joined.
    """
    scene = graph.scene
    radius = scene.min_turn_radius
    inner = points[1:-1]
    first = point_terminal(points[0]) if start_heading is None else pose_terminal(points[0], start_heading, radius)
    last = point_terminal(points[-1])
    if not inner:
        length, path = graph.shortest(first, last)
        return length, path, []
    # candidate options per waypoint: (angle, direction)
    angles = np.linspace(0.0, 2 * np.pi, ring, endpoint=False)
    options = [[(a, d) for d in (1.0, -1.0) for a in angles] for _ in inner]
    spacing = 2 * np.pi / ring
    best_choice = None
    for _ in range(zoom_rounds + 1):
        length, choice = _dp(graph, first, last, inner, options, radius)
        if not np.isfinite(length):
            if best_choice is None:
                return np.inf, None, []
            break
        best_choice = choice
        # zoom: keep each waypoint's direction, sample angles around the best one
        options = [
            [(a + da, d) for da in np.linspace(-spacing, spacing, zoom_samples)]
            for (a, d) in best_choice
        ]
        spacing = spacing * 2.0 / (zoom_samples - 1)
    terminals = [first] + [waypoint_circle(w, radius, a, d) for w, (a, d) in zip(inner, best_choice)] + [last]
    legs = []
    for a, b in zip(terminals, terminals[1:]):
        _, leg = graph.shortest(a, b)
        legs.append(leg)
    path = concatenate(legs).merged()
    return path.length, path, best_choice


def _dp(graph, first, last, inner, options, radius):
    """Minimum over one option per waypoint of the summed leg lengths; returns (length, choice)."""
    circles = [[waypoint_circle(w, radius, a, d) for (a, d) in opts] for w, opts in zip(inner, options)]
    cost, _ = graph.shortest_many([first], circles[0])
    acc = cost[0]
    back = []
    for prev, nxt in zip(circles, circles[1:]):
        leg, _ = graph.shortest_many(prev, nxt)
        total = acc[:, None] + leg
        back.append(np.argmin(total, axis=0))
        acc = total.min(axis=0)
    leg, _ = graph.shortest_many(circles[-1], [last])
    total = acc + leg[:, 0]
    k = int(np.argmin(total))
    if not np.isfinite(total[k]):
        return np.inf, None
    picks = [k]
    for b in reversed(back):
        picks.append(int(b[picks[-1]]))
    picks.reverse()
    return float(total[k]), [options[i][p] for i, p in enumerate(picks)]
