"""Seeded random scenes for scaling benchmarks and tests: many convex obstacles at the default scene's density.

The bounds grow with the obstacle count so each obstacle has about the room it has in the CUMCM-2012 scene
(12 obstacles in 800 x 800): a world of 1,000 obstacles is a bigger world, not a denser one.
"""

from __future__ import annotations

import math

import numpy as np

from sweeper_env.scene.model import Scene, scene_from_dict
from sweeper_env.scene.obstacles import SceneError

#: Area per obstacle in the default scene (800 x 800 / 12).
AREA_PER_OBSTACLE = 800.0 * 800.0 / 12
#: Draws per obstacle before random_scene gives up (obstacles that cannot all fit).
MAX_TRIES_PER_OBSTACLE = 2000


def random_scene(n_obstacles: int, seed: int = 0, radius: tuple[float, float] = (30.0, 100.0)) -> Scene:
    """A scene of ``n_obstacles`` seeded obstacles whose bounding circles (radii in ``radius``) do not overlap.

    A sixth are discs, a sixth axis-aligned rectangles (their parallel edges give the exact ties between
    tangent candidates that the default scene has), the rest convex polygons of 3 to 7 random vertices.
    Obstacles stay inside the bounds, which is what :func:`scene_from_dict` requires.
    """
    if isinstance(n_obstacles, bool) or not isinstance(n_obstacles, (int, np.integer)) or n_obstacles < 1:
        raise SceneError(f"random_scene: n_obstacles must be a whole number >= 1, got {n_obstacles!r}")
    if (len(radius) != 2 or not all(isinstance(v, (int, float, np.integer, np.floating)) and math.isfinite(v) for v in radius)
            or not 0 < radius[0] <= radius[1]):
        raise SceneError(f"random_scene: radius must be (lo, hi) with 0 < lo <= hi, got {radius!r}")
    rng = np.random.default_rng(seed)
    side = math.sqrt(n_obstacles * AREA_PER_OBSTACLE)
    if 2 * radius[0] >= side:
        raise SceneError(f"random_scene: obstacles of radius >= {radius[0]:g} do not fit in {side:.0f} x {side:.0f}")
    centers = np.zeros((0, 2))
    radii = np.zeros(0)
    obstacles = []
    tries = 0
    while len(obstacles) < n_obstacles:
        tries += 1
        if tries > MAX_TRIES_PER_OBSTACLE * n_obstacles:
            raise SceneError(f"random_scene: placed {len(obstacles)} of {n_obstacles} obstacles of radius "
                             f"{radius[0]:g}-{radius[1]:g} in {side:.0f} x {side:.0f} after {tries - 1} tries; "
                             f"they do not fit: ask for fewer or smaller ones")
        r = min(rng.uniform(*radius), side / 2)
        c = rng.uniform(r, side - r, 2)
        if len(radii) and np.any(np.hypot(*(centers - c).T) < radii + r):
            continue
        centers, radii = np.vstack([centers, c]), np.append(radii, r)
        kind = rng.integers(6)
        if kind == 0:
            obstacles.append({"type": "circle", "center": c.tolist(), "radius": r})
        elif kind == 1:
            half = r * np.array([math.cos(a := rng.uniform(0.2, 1.37)), math.sin(a)])  # corner on the circle
            lo, hi = c - half, c + half
            obstacles.append({"type": "polygon", "vertices": [[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]]})
        else:
            # Sorted angles on a circle make a convex polygon; a gap of at least 0.3 rad keeps it from thin slivers.
            while True:
                angles = np.sort(rng.uniform(0, 2 * math.pi, rng.integers(3, 8)))
                gaps = np.diff(np.append(angles, angles[0] + 2 * math.pi))
                if gaps.min() > 0.3 and gaps.max() < math.pi:
                    break
            obstacles.append({"type": "polygon", "vertices": (c + r * np.c_[np.cos(angles), np.sin(angles)]).tolist()})
    return scene_from_dict({"name": f"random-{n_obstacles}-{seed}", "bounds": [0, 0, side, side], "obstacles": obstacles})


__all__ = ["random_scene"]
