"""Seeded random scenes: :class:`SceneDistribution` (the env's ``scene="random"``: a new map every episode)
and :func:`random_scene` (many convex obstacles at the default scene's density, for scaling benchmarks).

The bounds grow with the obstacle count so each obstacle has about the room it has in the CUMCM-2012 scene
(12 obstacles in 800 x 800): a world of 1,000 obstacles is a bigger world, not a denser one.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Mapping

import numpy as np

from sweeper_env.scene.model import Scene, scene_from_dict
from sweeper_env.scene.obstacles import Circle, Obstacle, Polygon, SceneError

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


#: The scene seeds a scene distribution trains on (``[0, HELD_OUT_SEED)``); seeds from HELD_OUT_SEED on are
#: held out: ``agents/suites/scenes-200.json`` draws its scenes there.
HELD_OUT_SEED = 1_000_000
#: The obstacle kinds of a distribution, in the order of its ``kinds`` weights.
KINDS = ("polygon", "rectangle", "circle")


@dataclass(frozen=True)
class SceneDistribution:
    """Seeded scenes of a kind: ``draw(seed)`` gives the same :class:`Scene` for the same seed, anywhere.

    Each scene holds ``n_obstacles`` obstacles (a whole number drawn in [lo, hi]), each inside a bounding
    circle of radius drawn in ``radius``, of a kind drawn with the weights ``kinds`` (convex polygons of 3 to
    7 vertices, axis-aligned rectangles, discs). The circles are placed so that any two obstacles' margins
    (the obstacle grown by ``clearance``) are at least ``min_gap`` apart, and every margin is ``min_gap`` from
    the walls: the free space is one connected region (no pocket a start or goal could be shut in), every
    passage is at least ``min_gap`` wide, and every obstacle stays inside ``bounds``.

    The defaults match the CUMCM-2012 scene's density (12 obstacles in 800 x 800, on average); a drawn
    scene keeps that scene's clearance and robot.
    """

    n_obstacles: tuple[int, int] = (10, 14)
    radius: tuple[float, float] = (30.0, 100.0)
    kinds: tuple[float, float, float] = (4.0, 1.0, 1.0)
    min_gap: float = 10.0
    bounds: tuple[float, float, float, float] = (0.0, 0.0, 800.0, 800.0)
    clearance: float = 10.0
    name: str = "random"

    def __post_init__(self):
        set_ = object.__setattr__
        lo, hi = _pair(self.n_obstacles, "n_obstacles")
        if lo != int(lo) or hi != int(hi) or not 1 <= lo <= hi:
            raise SceneError(f"scene distribution: n_obstacles must be whole numbers (lo, hi) with 1 <= lo <= hi, "
                             f"got {self.n_obstacles!r}")
        set_(self, "n_obstacles", (int(lo), int(hi)))
        r = _pair(self.radius, "radius")
        if not 0 < r[0] <= r[1]:
            raise SceneError(f"scene distribution: radius must be (lo, hi) with 0 < lo <= hi, got {self.radius!r}")
        set_(self, "radius", r)
        w = np.asarray(self.kinds, float) if _reals(self.kinds, 3) else None
        if w is None or (w < 0).any() or w.sum() <= 0:
            raise SceneError(f"scene distribution: kinds must be 3 weights >= 0 (polygon, rectangle, circle), not all "
                             f"0, got {self.kinds!r}")
        set_(self, "kinds", tuple(w.tolist()))
        for name in ("min_gap", "clearance"):
            v = getattr(self, name)
            if not _reals([v], 1) or v < 0 or (name == "clearance" and v <= 0):
                raise SceneError(f"scene distribution: {name} must be a number {'>' if name == 'clearance' else '>='} 0, "
                                 f"got {v!r}")
            set_(self, name, float(v))
        if not _reals(self.bounds, 4) or not (self.bounds[0] < self.bounds[2] and self.bounds[1] < self.bounds[3]):
            raise SceneError(f"scene distribution: bounds must be [xmin, ymin, xmax, ymax] with min < max, got {self.bounds!r}")
        set_(self, "bounds", tuple(float(b) for b in self.bounds))
        x0, y0, x1, y1 = self.bounds
        room = min(x1 - x0, y1 - y0) - 2 * (self.radius[0] + self.clearance + self.min_gap)
        if room < 0:
            raise SceneError(f"scene distribution: an obstacle of radius {self.radius[0]:g} with its margin and gap does "
                             f"not fit in the bounds {self.bounds}")

    @classmethod
    def from_dict(cls, params) -> "SceneDistribution":
        """A distribution from keyword parameters (the env's ``scene_params``); unknown keys are refused."""
        if isinstance(params, SceneDistribution):
            return params
        if not isinstance(params, Mapping):
            raise SceneError(f"scene_params must be a dict of {list(_FIELDS)}, got {type(params).__name__}")
        unknown = sorted(set(params) - set(_FIELDS), key=str)
        if unknown:
            raise SceneError(f"unknown scene_params {unknown}; the parameters are {list(_FIELDS)}")
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in params.items()})

    def template(self) -> Scene:
        """The scene without obstacles: the bounds, clearance and robot every drawn scene shares."""
        return Scene((), bounds=self.bounds, clearance=self.clearance, name=self.name)

    def draw(self, seed: int) -> Scene:
        """The scene of ``seed`` (a whole number >= 0)."""
        if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise SceneError(f"'scene_seed' must be a whole number >= 0, got {seed!r}")
        return _draw(self, int(seed))


@lru_cache(maxsize=16)  # a replayed seed (an evaluation's, a reset's option) is the same Scene object again
def _draw(dist: SceneDistribution, seed: int) -> Scene:
    rng = np.random.default_rng([seed, _STREAM])
    x0, y0, x1, y1 = dist.bounds
    c, gap = dist.clearance, dist.min_gap
    n = int(rng.integers(dist.n_obstacles[0], dist.n_obstacles[1] + 1))
    weights = np.asarray(dist.kinds) / sum(dist.kinds)
    cdf = weights.cumsum()
    cdf /= cdf[-1]  # what rng.choice(3, p=weights) draws from, one uniform a draw (the same stream, faster)
    centers, radii = np.zeros((n, 2)), np.zeros(n)
    obstacles = []
    for k in range(n):
        for _ in range(MAX_TRIES_PER_OBSTACLE // PLACE_BLOCK):
            r = rng.uniform(*dist.radius, PLACE_BLOCK)
            wall = r + c + gap
            u = rng.uniform(0.0, 1.0, (PLACE_BLOCK, 2))
            px = x0 + wall + u[:, 0] * np.maximum(x1 - x0 - 2 * wall, 0)
            py = y0 + wall + u[:, 1] * np.maximum(y1 - y0 - 2 * wall, 0)
            ok = (x1 - x0 >= 2 * wall) & (y1 - y0 >= 2 * wall)
            if k:
                apart = np.hypot(px[:, None] - centers[None, :k, 0], py[:, None] - centers[None, :k, 1])
                ok &= (apart >= r[:, None] + radii[None, :k] + 2 * c + gap).all(axis=1)
            hit = np.flatnonzero(ok)
            if len(hit):
                centers[k], radii[k] = (px[hit[0]], py[hit[0]]), r[hit[0]]
                break
        else:
            raise SceneError(f"scene distribution {dist.name!r}, seed {seed}: placed {k} of {n} obstacles of radius "
                             f"{dist.radius[0]:g}-{dist.radius[1]:g} with gap {gap:g} in {dist.bounds}; they do not "
                             f"fit: ask for fewer, smaller ones or a smaller gap")
        obstacles.append(_obstacle(rng, KINDS[int(cdf.searchsorted(rng.random(), side="right"))], centers[k], radii[k], k + 1))
    return Scene(tuple(obstacles), bounds=dist.bounds, clearance=c, name=f"{dist.name}-{seed}")


def _obstacle(rng: np.random.Generator, kind: str, centre: np.ndarray, r: float, oid: int) -> Obstacle:
    """One obstacle of ``kind`` inside the circle (centre, r), touching it."""
    if kind == "circle":
        return Circle(centre, float(r), id=oid)
    if kind == "rectangle":
        a = rng.uniform(0.2, 1.37)  # the corner's angle on the circle: aspect ratios up to about 5
        hx, hy = r * math.cos(a), r * math.sin(a)
        cx, cy = centre
        return Polygon.convex([[cx - hx, cy - hy], [cx + hx, cy - hy], [cx + hx, cy + hy], [cx - hx, cy + hy]],
                              name="rectangle", id=oid)
    # vertices on the circle at gaps of 0.3 rad plus a random share of the rest: a convex polygon, no sliver;
    # a gap of pi or more would leave the centre outside (a thin cap), so those draws are redone
    k = int(rng.integers(3, 8))
    while True:
        gaps = MIN_VERTEX_GAP + (2 * math.pi - k * MIN_VERTEX_GAP) * rng.dirichlet(np.ones(k))
        if gaps.max() < math.pi:
            angles = rng.uniform(0, 2 * math.pi) + np.cumsum(gaps)
            return Polygon.convex(centre + r * np.stack([np.cos(angles), np.sin(angles)], axis=1), id=oid)


def _pair(value, what: str) -> tuple[float, float]:
    if not _reals(value, 2):
        raise SceneError(f"scene distribution: {what} must be (lo, hi), two numbers, got {value!r}")
    return float(value[0]), float(value[1])


def _reals(values, n: int) -> bool:
    try:
        ok = len(values) == n
    except TypeError:
        return False
    return ok and all(isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_))
                      and math.isfinite(v) for v in values)


#: The smallest angle (radians) between neighbouring vertices of a drawn polygon, seen from its centre.
MIN_VERTEX_GAP = 0.3
#: Candidate places drawn per try when placing an obstacle.
PLACE_BLOCK = 32
#: Separates a distribution's generator from anything else seeded with the same number.
_STREAM = 0x5CE7E
_FIELDS = tuple(f.name for f in dataclasses.fields(SceneDistribution))

#: The named distributions (``scene="random"``, ``scene="random-dense"``).
SCENE_DISTRIBUTIONS: dict[str, SceneDistribution] = {
    "random": SceneDistribution(),
    "random-dense": SceneDistribution(n_obstacles=(20, 26), radius=(20.0, 70.0), min_gap=2.0, name="random-dense"),
}


def scene_distribution(name_or_params) -> SceneDistribution:
    """A named distribution, or one from its parameters."""
    if isinstance(name_or_params, str):
        try:
            return SCENE_DISTRIBUTIONS[name_or_params]
        except KeyError:
            raise SceneError(f"unknown scene distribution {name_or_params!r}; use one of {list(SCENE_DISTRIBUTIONS)}") from None
    return SceneDistribution.from_dict(name_or_params)


__all__ = ["HELD_OUT_SEED", "SCENE_DISTRIBUTIONS", "SceneDistribution", "random_scene", "scene_distribution"]
