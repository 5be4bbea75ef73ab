"""Matplotlib drawing of a scene (obstacles and their clearance margins) shared by every picture."""

from __future__ import annotations

import numpy as np
from matplotlib.patches import Circle

from sweeper_env import geometry
from sweeper_env.scene import Scene


def margin_outline(obstacle, clearance: float, n_arc: int = 16) -> np.ndarray:
    """Outline (N, 2) of an obstacle inflated by ``clearance`` (rounded corners)."""
    if not hasattr(obstacle, "vertices"):
        return obstacle.center + (obstacle.radius + clearance) * geometry.unit(np.linspace(0, 2 * np.pi, 90))
    v = obstacle.vertices
    edges = np.roll(v, -1, axis=0) - v
    normals = np.arctan2(-edges[:, 0], edges[:, 1])  # outward normal angle of each CCW edge
    pts = []
    for i in range(len(v)):
        a0, a1 = normals[i - 1], normals[i]
        a1 = a0 + np.mod(a1 - a0, 2 * np.pi)
        pts.append(v[i] + clearance * geometry.unit(np.linspace(a0, a1, n_arc)))
    return np.concatenate(pts)


def draw_scene(ax, scene: Scene) -> None:
    x0, y0, x1, y1 = scene.bounds
    for o in scene.obstacles:
        m = margin_outline(o, scene.clearance)
        ax.fill(m[:, 0], m[:, 1], color="#f3d9d9", lw=0)
    for o in scene.obstacles:
        if hasattr(o, "vertices"):
            ax.fill(o.vertices[:, 0], o.vertices[:, 1], color="#555555")
        else:
            ax.add_patch(Circle(o.center, o.radius, color="#555555"))
        c = o.vertices.mean(axis=0) if hasattr(o, "vertices") else o.center
        ax.text(c[0], c[1], str(o.id), color="white", ha="center", va="center", fontsize=8)
    for name, p in scene.points.items():
        ax.plot(*p, "ko", ms=4)
        ax.annotate(name, p, textcoords="offset points", xytext=(4, 4), fontsize=9)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.grid(alpha=0.2)
