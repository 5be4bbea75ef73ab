"""Matplotlib drawing of a scene (obstacles and their clearance margins) shared by every picture."""

from __future__ import annotations

from sweeper_env.scene import Scene


def draw_scene(ax, scene: Scene) -> None:
    x0, y0, x1, y1 = scene.bounds
    for o in scene.obstacles:
        m = o.outline(scene.clearance)
        ax.fill(m[:, 0], m[:, 1], color="#f3d9d9", lw=0)
    for o in scene.obstacles:
        shape = o.outline()
        ax.fill(shape[:, 0], shape[:, 1], color="#555555")
        lo, hi = o.bounding_box()
        c = (lo + hi) / 2
        ax.text(c[0], c[1], str(o.id), color="white", ha="center", va="center", fontsize=8)
    for name, p in scene.points.items():
        ax.plot(*p, "ko", ms=4)
        ax.annotate(name, p, textcoords="offset points", xytext=(4, 4), fontsize=9)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.grid(alpha=0.2)
