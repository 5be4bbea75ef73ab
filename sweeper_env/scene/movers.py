"""Moving obstacles: rigid shapes in translation along known trajectories, and the certified distance of a
robot's motion to them.

A :class:`Mover` is a disc or a convex polygon whose reference point moves at a constant speed along a
trajectory: back and forth on a segment (``"segment"``), around a circle (``"circle"``) or along a closed
polyline (``"polyline"``), starting at a ``phase`` (the fraction of one cycle done at time 0). Its position
at any time is a closed form, so the env, the baseline planner and the tests all read the same motion.

:func:`min_distance` gives the smallest distance between a moving point (the robot driving one control
period) and a mover over a time interval, to within ``tol`` (1e-6 by default), by branch and bound with a
certified lower bound on every sub-interval: the distance changes no faster than the relative speed
(a Lipschitz bound), and, away from the shape, it bends no faster than the relative acceleration plus
``speed^2 / distance`` allow (a second-order bound, which settles near-tangent passes in a few dozen
evaluations). The interval is first cut where the mover turns a corner (its velocity jumps there).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from sweeper_env.scene.obstacles import SceneError

SHAPES = ("disc", "polygon")
PATHS = ("segment", "circle", "polyline")
MOVER_KEYS = ("name", "shape", "radius", "vertices", "path", "points", "center", "path_radius", "speed", "phase",
              "clockwise")
#: The default speed of a mover given without one: half the robot's top speed.
DEFAULT_SPEED = 2.5
#: Branch and bound stops after this many halvings of the interval (2^-60 of a period: beyond float noise).
MAX_ROUNDS = 60


def _number(value: Any, what: str, *, positive: bool = False, minimum: float | None = None) -> float:
    ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))
    if not ok or not math.isfinite(float(value)):
        raise SceneError(f"{what} must be a finite number, got {value!r}")
    value = float(value)
    if positive and value <= 0:
        raise SceneError(f"{what} must be > 0, got {value!r}")
    if minimum is not None and value < minimum:
        raise SceneError(f"{what} must be >= {minimum:g}, got {value!r}")
    return value


def _points(value: Any, what: str, count: int | None = None, at_least: int = 1) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise SceneError(f"{what} must be a list of [x, y] points, got {value!r}") from None
    if arr.ndim != 2 or arr.shape[1] != 2 or not np.isfinite(arr).all():
        raise SceneError(f"{what} must be a list of finite [x, y] points, got {value!r}")
    if (count is not None and len(arr) != count) or len(arr) < at_least:
        n = f"exactly {count}" if count is not None else f"at least {at_least}"
        raise SceneError(f"{what} must hold {n} points, got {len(arr)}")
    return arr


@dataclass(frozen=True, eq=False)
class Mover:
    """One moving obstacle: a shape (a disc of ``radius`` or a convex polygon of ``vertices`` around its
    reference point) in translation along a trajectory at ``speed`` (units per second).

    - ``path="segment"``: ``points`` = [a, b]; it goes a -> b -> a -> ... (a cycle is twice |ab|);
    - ``path="polyline"``: ``points`` = [p0, p1, ...], closed (p_last -> p0 closes the cycle);
    - ``path="circle"``: around ``center`` at ``path_radius``, counter-clockwise unless ``clockwise``.

    ``phase`` in [0, 1) is the fraction of a cycle done at time 0 (a circle's starts at angle 2 pi phase).
    Built through :func:`mover_from_dict` (or directly), it is validated: errors name the mover.
    """

    name: str
    shape: str
    radius: float = 0.0
    vertices: tuple = ()
    path: str = "segment"
    points: tuple = ()
    path_radius: float = 0.0
    speed: float = DEFAULT_SPEED
    phase: float = 0.0
    clockwise: bool = False
    _arrays: dict = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self):
        what = f"mover {self.name!r}"
        set_ = object.__setattr__
        if self.shape not in SHAPES:
            raise SceneError(f"{what}: 'shape' must be one of {list(SHAPES)}, got {self.shape!r}")
        if self.path not in PATHS:
            raise SceneError(f"{what}: 'path' must be one of {list(PATHS)}, got {self.path!r}")
        if self.shape == "disc":
            set_(self, "radius", _number(self.radius, f"{what}: 'radius'", positive=True))
            verts = np.zeros((0, 2))
        else:
            verts = _points(self.vertices, f"{what}: 'vertices'", at_least=3)
            e1, e2 = np.roll(verts, -1, axis=0) - verts, np.roll(verts, -2, axis=0) - np.roll(verts, -1, axis=0)
            cross = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
            if cross.min() <= 0:
                if cross.max() < 0:
                    verts = verts[::-1]
                    cross = -cross[::-1]
                if cross.min() <= 0:
                    raise SceneError(f"{what}: 'vertices' must make a convex polygon (no three in a line), got {self.vertices!r}")
            if np.hypot(*verts.T).min() <= 0 or not _inside_convex(verts, np.zeros(2)):
                raise SceneError(f"{what}: the polygon's 'vertices' are relative to the mover's reference point, which must "
                                 f"lie strictly inside it; got {self.vertices!r}")
            set_(self, "vertices", tuple(map(tuple, verts.tolist())))
            set_(self, "radius", float(np.hypot(*verts.T).max()))
        set_(self, "speed", _number(self.speed, f"{what}: 'speed'", minimum=0.0))
        set_(self, "phase", _number(self.phase, f"{what}: 'phase'", minimum=0.0))
        if self.phase >= 1.0:
            raise SceneError(f"{what}: 'phase' is a fraction of a cycle, in [0, 1); got {self.phase!r}")
        if not isinstance(self.clockwise, (bool, np.bool_)):
            raise SceneError(f"{what}: 'clockwise' must be true or false, got {self.clockwise!r}")
        if self.path == "circle":
            pts = _points(self.points, f"{what}: 'center'", count=1)
            set_(self, "path_radius", _number(self.path_radius, f"{what}: 'path_radius'", positive=True))
        else:
            pts = _points(self.points, f"{what}: 'points'", count=2 if self.path == "segment" else None, at_least=2)
            seg = np.hypot(*(np.roll(pts, -1, axis=0) - pts).T)
            if seg.min() <= 0:
                raise SceneError(f"{what}: consecutive 'points' of its path coincide: {pts.tolist()}")
        set_(self, "points", tuple(map(tuple, pts.tolist())))
        a = self._arrays
        a["verts"] = verts
        a["verts_py"] = [tuple(v) for v in verts.tolist()]  # the scalar look-ups below run in plain Python
        if self.path != "circle":
            closed = np.vstack([pts, pts[:1]])
            lengths = np.hypot(*np.diff(closed, axis=0).T)
            a["closed"], a["cum"] = closed, np.concatenate([[0.0], np.cumsum(lengths)])
            a["dirs"] = np.diff(closed, axis=0) / lengths[:, None]
            a["closed_py"], a["cum_py"], a["dirs_py"] = closed.tolist(), a["cum"].tolist(), a["dirs"].tolist()

    # -- the trajectory -------------------------------------------------------------------------------

    @property
    def cycle(self) -> float:
        """The length of one cycle of the trajectory."""
        if self.path == "circle":
            return 2 * math.pi * self.path_radius
        return float(self._arrays["cum"][-1])

    @property
    def acceleration(self) -> float:
        """The largest acceleration between corners (0 on straight legs)."""
        return self.speed ** 2 / self.path_radius if self.path == "circle" else 0.0

    def position(self, t) -> np.ndarray:
        """The reference point at time(s) ``t``: (2,) for a scalar, (T, 2) for an array."""
        t = np.asarray(t, float)
        flat = np.atleast_1d(t)
        if self.path == "circle":
            angle = self._angle(flat)
            out = np.asarray(self.points[0]) + self.path_radius * np.stack([np.cos(angle), np.sin(angle)], axis=1)
        else:
            a = self._arrays
            u = np.mod(self.phase * self.cycle + self.speed * flat, self.cycle)
            k = np.clip(np.searchsorted(a["cum"], u, side="right") - 1, 0, len(a["dirs"]) - 1)
            out = a["closed"][k] + (u - a["cum"][k])[:, None] * a["dirs"][k]
        return out.reshape(t.shape + (2,))

    def velocity(self, t) -> np.ndarray:
        """The velocity at time(s) ``t`` (at a corner, the leg's it starts)."""
        t = np.asarray(t, float)
        flat = np.atleast_1d(t)
        if self.path == "circle":
            angle = self._angle(flat)
            sign = -1.0 if self.clockwise else 1.0
            out = sign * self.speed * np.stack([-np.sin(angle), np.cos(angle)], axis=1)
        else:
            a = self._arrays
            u = np.mod(self.phase * self.cycle + self.speed * flat, self.cycle)
            k = np.clip(np.searchsorted(a["cum"], u, side="right") - 1, 0, len(a["dirs"]) - 1)
            out = self.speed * a["dirs"][k]
        return out.reshape(t.shape + (2,))

    def position_xy(self, t: float) -> tuple[float, float]:
        """:meth:`position` at one time, as two floats (the same arithmetic, in plain Python: the env's per-step
        look-ups are scalars, where numpy's call overhead would dominate)."""
        if self.path == "circle":
            a = self._angle(t)
            c = self.points[0]
            return c[0] + self.path_radius * math.cos(a), c[1] + self.path_radius * math.sin(a)
        arr = self._arrays
        cum = arr["cum_py"]
        u = (self.phase * cum[-1] + self.speed * t) % cum[-1]
        k = min(max(bisect.bisect_right(cum, u) - 1, 0), len(cum) - 2)
        p, d = arr["closed_py"][k], arr["dirs_py"][k]
        return p[0] + (u - cum[k]) * d[0], p[1] + (u - cum[k]) * d[1]

    def velocity_xy(self, t: float) -> tuple[float, float]:
        """:meth:`velocity` at one time, as two floats."""
        if self.path == "circle":
            a = self._angle(t)
            sign = -1.0 if self.clockwise else 1.0
            return -sign * self.speed * math.sin(a), sign * self.speed * math.cos(a)
        arr = self._arrays
        cum = arr["cum_py"]
        u = (self.phase * cum[-1] + self.speed * t) % cum[-1]
        k = min(max(bisect.bisect_right(cum, u) - 1, 0), len(cum) - 2)
        d = arr["dirs_py"][k]
        return self.speed * d[0], self.speed * d[1]

    def distance_xy(self, qx: float, qy: float) -> float:
        """:meth:`distance` of one offset, as a float."""
        if self.shape == "disc":
            return math.hypot(qx, qy) - self.radius
        verts = self._arrays["verts_py"]
        best, inside = math.inf, True
        for j in range(len(verts)):
            ax, ay = verts[j]
            bx, by = verts[(j + 1) % len(verts)]
            ex, ey = bx - ax, by - ay
            rx, ry = qx - ax, qy - ay
            s = min(max((rx * ex + ry * ey) / (ex * ex + ey * ey), 0.0), 1.0)
            best = min(best, math.hypot(rx - s * ex, ry - s * ey))
            if ex * ry - ey * rx <= 0:
                inside = False
        return -best if inside else best

    def _angle(self, t):
        sign = -1.0 if self.clockwise else 1.0
        return 2 * math.pi * self.phase + sign * self.speed * t / self.path_radius

    def corner_times(self, t0: float, t1: float) -> list[float]:
        """The times in (t0, t1) where the mover turns a corner of its polyline (its velocity jumps)."""
        if self.path == "circle" or self.speed == 0 or t1 <= t0:
            return []
        cyc, cum = self.cycle, self._arrays["cum"]
        u0 = self.phase * cyc + self.speed * t0
        u1 = self.phase * cyc + self.speed * t1
        out = []
        for n in range(int(math.floor(u0 / cyc)), int(math.floor(u1 / cyc)) + 1):
            for c in cum[:-1]:
                u = n * cyc + c
                if u0 < u < u1:
                    out.append((u - self.phase * cyc) / self.speed)
        return sorted(out)

    def trajectory_points(self, spacing: float = 2.0) -> np.ndarray:
        """Points along the whole trajectory of the reference point, at most ``spacing`` apart."""
        if self.path == "circle":
            n = max(16, int(math.ceil(self.cycle / spacing)))
            a = np.linspace(0, 2 * math.pi, n, endpoint=False)
            return np.asarray(self.points[0]) + self.path_radius * np.stack([np.cos(a), np.sin(a)], axis=1)
        closed = self._arrays["closed"]
        out = []
        for p, q in zip(closed[:-1], closed[1:]):
            n = max(1, int(math.ceil(np.hypot(*(q - p)) / spacing)))
            out.append(p + np.linspace(0, 1, n, endpoint=False)[:, None] * (q - p))
        return np.concatenate(out)

    def reach_distance(self, point) -> float:
        """A lower bound on the distance from ``point`` to the mover's shape at any time: its distance to the
        trajectory of the reference point minus the shape's bounding radius (exact for a disc)."""
        p = np.asarray(point, float)
        if self.path == "circle":
            d = abs(float(np.hypot(*(p - np.asarray(self.points[0])))) - self.path_radius)
        else:
            closed = self._arrays["closed"]
            a, b = closed[:-1], closed[1:]
            ab = b - a
            s = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.einsum("ij,ij->i", ab, ab), 0.0, 1.0)
            d = float(np.hypot(*(a + s[:, None] * ab - p).T).min())
        return d - self.radius

    def trajectory_box(self) -> tuple[np.ndarray, np.ndarray]:
        """The box the shape stays in at all times."""
        if self.path == "circle":
            c = np.asarray(self.points[0])
            return c - self.path_radius - self.radius, c + self.path_radius + self.radius
        pts = np.asarray(self.points)
        if self.shape == "disc":
            return pts.min(axis=0) - self.radius, pts.max(axis=0) + self.radius
        v = self._arrays["verts"]
        return pts.min(axis=0) + v.min(axis=0), pts.max(axis=0) + v.max(axis=0)

    # -- the shape --------------------------------------------------------------------------------------

    def distance(self, q: np.ndarray) -> np.ndarray:
        """Signed distance from offsets ``q`` (..., 2) (a point minus the reference point) to the shape."""
        q = np.asarray(q, float)
        if self.shape == "disc":
            return np.hypot(q[..., 0], q[..., 1]) - self.radius
        return convex_signed_distance(self._arrays["verts"], q)

    def outline(self, t: float, n_arc: int = 24) -> np.ndarray:
        """The shape's outline at time ``t`` (for drawing)."""
        c = self.position(float(t))
        if self.shape == "disc":
            a = np.linspace(0, 2 * math.pi, n_arc, endpoint=False)
            return c + self.radius * np.stack([np.cos(a), np.sin(a)], axis=1)
        return c + self._arrays["verts"]

    def ray_hits(self, origin: np.ndarray, dx: np.ndarray, dy: np.ndarray, t: float) -> np.ndarray:
        """Distance along each ray (unit directions ``dx``, ``dy``) from ``origin`` to the shape at time
        ``t`` (inf where a ray misses; 0 from inside it)."""
        o = np.asarray(self.position(float(t))) - np.asarray(origin, float)
        if self.shape == "disc":
            proj = dx * o[0] + dy * o[1]
            disc = proj * proj - (o @ o - self.radius ** 2)
            root = np.sqrt(np.maximum(disc, 0.0))
            near = np.where(proj - root >= 0, proj - root, proj + root)
            near = np.where((disc < 0) | (near < 0), np.inf, near)
            return np.where(o @ o <= self.radius ** 2, 0.0, near)
        v = self._arrays["verts"] + o  # relative to the origin
        a, s = v, np.roll(v, -1, axis=0) - v
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / (dx[:, None] * s[None, :, 1] - dy[:, None] * s[None, :, 0])
            tt = (a[None, :, 0] * s[None, :, 1] - a[None, :, 1] * s[None, :, 0]) * inv
            uu = (a[None, :, 0] * dy[:, None] - a[None, :, 1] * dx[:, None]) * inv
        tt = np.where((tt >= 0) & (uu >= 0) & (uu <= 1), tt, np.inf)
        hit = tt.min(axis=1)
        return np.where(_inside_convex(v, np.zeros(2)), 0.0, hit)

    def to_dict(self) -> dict:
        out: dict = {"name": self.name, "shape": self.shape}
        if self.shape == "disc":
            out["radius"] = self.radius
        else:
            out["vertices"] = [list(p) for p in self.vertices]
        out["path"] = self.path
        if self.path == "circle":
            out["center"], out["path_radius"] = list(self.points[0]), self.path_radius
            out["clockwise"] = bool(self.clockwise)
        else:
            out["points"] = [list(p) for p in self.points]
        out["speed"], out["phase"] = self.speed, self.phase
        return out

    def cache_key(self) -> tuple:
        return tuple(sorted((k, _freeze(v)) for k, v in self.to_dict().items()))


def _freeze(v):
    return tuple(map(_freeze, v)) if isinstance(v, list) else v


def _inside_convex(verts: np.ndarray, p: np.ndarray) -> bool:
    e = np.roll(verts, -1, axis=0) - verts
    return bool((e[:, 0] * (p[1] - verts[:, 1]) - e[:, 1] * (p[0] - verts[:, 0]) > 0).all())


def convex_signed_distance(verts: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Signed distance from points ``q`` (..., 2) to the CCW convex polygon ``verts`` (negative inside)."""
    a = verts
    b = np.roll(verts, -1, axis=0)
    ab = b - a
    rel = q[..., None, :] - a  # (..., E, 2)
    s = np.clip(np.einsum("...ek,ek->...e", rel, ab) / np.einsum("ek,ek->e", ab, ab), 0.0, 1.0)
    near = rel - s[..., None] * ab
    d = np.hypot(near[..., 0], near[..., 1]).min(axis=-1)
    side = ab[:, 0] * rel[..., 1] - ab[:, 1] * rel[..., 0]  # > 0: left of (inside) the CCW edge
    inside = (side > 0).all(axis=-1)
    return np.where(inside, -d, d)


def mover_from_dict(raw: Mapping[str, Any], index: int = 0) -> Mover:
    """A :class:`Mover` from a spec (a scene file's ``movers`` entry, or the env's ``movers`` option); errors
    name the mover (its ``name``, else its place in the list)."""
    if isinstance(raw, Mover):
        return raw
    if not isinstance(raw, Mapping):
        raise SceneError(f"mover #{index}: a mover spec must be an object (a dict), got {type(raw).__name__}")
    name = raw.get("name", f"mover{index}")
    unknown = sorted(set(raw) - set(MOVER_KEYS), key=str)
    if unknown:
        raise SceneError(f"mover #{index} ({name!r}): unknown keys {unknown}; a mover's keys are {list(MOVER_KEYS)}")
    path = raw.get("path", "segment")
    if path == "circle":
        if "points" in raw or "center" not in raw:
            raise SceneError(f"mover #{index} ({name!r}): a circle path takes 'center' and 'path_radius', not 'points'")
        points = [raw["center"]]
    else:
        if "center" in raw or "path_radius" in raw or "points" not in raw:
            raise SceneError(f"mover #{index} ({name!r}): a {path!r} path takes 'points'")
        points = raw["points"]
    try:
        return Mover(name=str(name), shape=raw.get("shape", "disc"), radius=raw.get("radius", 0.0),
                     vertices=raw.get("vertices", ()), path=path, points=points,
                     path_radius=raw.get("path_radius", 0.0), speed=raw.get("speed", DEFAULT_SPEED),
                     phase=raw.get("phase", 0.0), clockwise=raw.get("clockwise", False))
    except SceneError as exc:
        raise SceneError(f"mover #{index}: {exc}") from None


def check_movers(movers: Sequence, bounds: Sequence[float]) -> tuple[Mover, ...]:
    """Specs (or Movers) as validated Movers whose shapes stay inside ``bounds`` at all times."""
    if isinstance(movers, (str, bytes, Mapping)) or not isinstance(movers, Sequence):
        raise SceneError(f"movers must be a list of mover specs, got {type(movers).__name__}")
    out = []
    x0, y0, x1, y1 = bounds
    for k, raw in enumerate(movers):
        m = mover_from_dict(raw, k)
        lo, hi = m.trajectory_box()
        if lo[0] < x0 - 1e-9 or lo[1] < y0 - 1e-9 or hi[0] > x1 + 1e-9 or hi[1] > y1 + 1e-9:
            raise SceneError(f"mover #{k} ({m.name!r}): its trajectory leaves the square {list(bounds)} (the shape "
                             f"reaches {lo.round(3).tolist()} to {hi.round(3).tolist()})")
        out.append(m)
    names = [m.name for m in out]
    if len(set(names)) != len(names):
        raise SceneError(f"movers share names {sorted({n for n in names if names.count(n) > 1})}; names must differ")
    return tuple(out)


# -- the certified distance ------------------------------------------------------------------------------


def min_distance(mover: Mover, point_at: Callable[[np.ndarray], np.ndarray], t0: float, t1: float, speed: float,
                 acceleration: float = 0.0, tol: float = 1e-6, cutoff: float = math.inf,
                 stop_below: float = -math.inf) -> tuple[float, float]:
    """(distance, lower bound): the smallest distance over [t0, t1] between the point ``point_at(t)`` (T,) ->
    (T, 2), moving no faster than ``speed`` with an acceleration of at most ``acceleration``, and the shape of
    ``mover``. The distance is one actually attained (an upper bound on the minimum) and the lower bound is
    certified; they differ by at most ``tol`` unless the minimum is at least ``cutoff``, where the search
    stops early (the pair is then (inf, lower bound >= cutoff)). With ``stop_below``, it also stops as soon as a
    distance below it is found (a yes-or-no question: "does it come closer than that?").
    """
    cuts = [t0, *mover.corner_times(t0, t1), t1]
    lip = speed + mover.speed
    accel = acceleration + mover.acceleration

    def f(t):
        return mover.distance(point_at(t) - mover.position(t))

    a = np.array(cuts[:-1], float)
    b = np.array(cuts[1:], float)
    keep = b > a
    a, b = a[keep], b[keep]
    if len(a) == 0:
        a = b = np.array([float(t0)])
    fa, fb = f(a), f(b)
    best = float(min(fa.min(), fb.min()))
    lower = best
    for _ in range(MAX_ROUNDS):
        if best < stop_below:
            return best, -math.inf
        w = b - a
        lb = np.minimum(fa, fb) - np.maximum(0.0, lip * w / 2 - np.abs(fa - fb) / 2)  # Lipschitz (exact form)
        positive = lb > 0
        if positive.any():  # the second-order bound, where the interval keeps off the shape
            m2 = accel + lip * lip / np.where(positive, lb, 1.0)
            lb = np.where(positive, np.maximum(lb, np.minimum(fa, fb) - m2 * w * w / 8), lb)
        open_ = (lb < best - tol) & (lb < cutoff)
        done = ~open_
        if done.any():
            lower = min(lower, float(lb[done].min()))
        if not open_.any():
            break
        a, b, fa, fb = a[open_], b[open_], fa[open_], fb[open_]
        mid = (a + b) / 2
        fm = f(mid)
        best = min(best, float(fm.min()))
        a, b = np.concatenate([a, mid]), np.concatenate([mid, b])
        fa, fb = np.concatenate([fa, fm]), np.concatenate([fm, fb])
    else:  # out of rounds (only a pathological motion): the open intervals' bounds still hold
        w = b - a
        lower = min(lower, float((np.minimum(fa, fb) - lip * w / 2).min()))
    lower = min(lower, best)
    if best >= cutoff:
        return math.inf, max(lower, cutoff) if lower >= cutoff else lower
    return best, lower


# -- random movers ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class MoverDistribution:
    """How ``movers="random"`` draws its movers: sizes (bounding radius), speeds, trajectory kinds and sizes.

    Each mover's trajectory keeps ``clearance`` plus its size away from the episode's start and goal (so a
    robot standing at either is never hit) and its shape off the static obstacles (movers pass nothing
    through walls); both are drawn again until they do, at most ``tries`` times each.
    """

    size: tuple[float, float] = (8.0, 18.0)
    speed: tuple[float, float] = (1.0, 3.0)
    kinds: tuple[tuple[str, float], ...] = (("segment", 0.5), ("circle", 0.25), ("polyline", 0.25))
    shapes: tuple[tuple[str, float], ...] = (("disc", 0.5), ("polygon", 0.5))
    segment_length: tuple[float, float] = (80.0, 250.0)
    circle_radius: tuple[float, float] = (30.0, 90.0)
    polyline_span: float = 160.0
    tries: int = 400

    def draw(self, rng: np.random.Generator, n: int, scene, avoid: Sequence[np.ndarray],
             clearance: Callable[[np.ndarray], np.ndarray] | None = None) -> tuple[Mover, ...]:
        """``n`` movers drawn with ``rng`` for ``scene``, keeping off the points ``avoid``; ``clearance`` (points ->
        distances to the nearest obstacle, the env's compiled one) stands in for the scene's own."""
        clearance = clearance or (lambda points: _obstacle_distance(scene, points))
        return tuple(self._one(rng, k, scene, avoid, clearance) for k in range(int(n)))

    def _one(self, rng, k: int, scene, avoid, clearance) -> Mover:
        x0, y0, x1, y1 = scene.bounds
        kinds, kw = zip(*self.kinds)
        shapes, sw = zip(*self.shapes)
        for _ in range(self.tries):
            size = float(rng.uniform(*self.size))
            shape = shapes[int(rng.choice(len(shapes), p=np.array(sw) / sum(sw)))]
            path = kinds[int(rng.choice(len(kinds), p=np.array(kw) / sum(kw)))]
            spec: dict = {"name": f"mover{k}", "shape": shape, "path": path, "speed": float(rng.uniform(*self.speed)),
                          "phase": float(rng.uniform(0.0, 1.0))}
            if shape == "disc":
                spec["radius"] = size
            else:
                m = int(rng.integers(3, 7))
                angles = np.linspace(0, 2 * math.pi, m, endpoint=False) + rng.uniform(0, 2 * math.pi)
                radii = size * rng.uniform(0.7, 1.0, m)
                radii[0] = size
                spec["vertices"] = np.stack([radii * np.cos(angles), radii * np.sin(angles)], axis=1).tolist()
            lo = np.array([x0 + size, y0 + size])
            hi = np.array([x1 - size, y1 - size])
            if path == "circle":
                r = float(rng.uniform(*self.circle_radius))
                spec["center"] = rng.uniform(lo + r, hi - r).tolist()
                spec["path_radius"] = r
                spec["clockwise"] = bool(rng.integers(2))
            elif path == "segment":
                a = rng.uniform(lo, hi)
                angle = rng.uniform(0, 2 * math.pi)
                b = a + float(rng.uniform(*self.segment_length)) * np.array([math.cos(angle), math.sin(angle)])
                spec["points"] = [a.tolist(), np.clip(b, lo, hi).tolist()]
            else:
                c = rng.uniform(lo, hi)
                m = int(rng.integers(3, 5))
                angles = np.sort(rng.uniform(0, 2 * math.pi, m))
                r = rng.uniform(0.3, 0.5, m) * self.polyline_span
                pts = c + np.stack([r * np.cos(angles), r * np.sin(angles)], axis=1)
                spec["points"] = np.clip(pts, lo, hi).tolist()
            try:
                mover = check_movers([spec], scene.bounds)[0]
            except SceneError:
                continue  # a degenerate draw (clipped to a point, a sliver polygon): draw again
            if any(mover.reach_distance(p) < scene.clearance for p in avoid):
                continue
            track = mover.trajectory_points(4.0)
            if len(scene.obstacles) and clearance(track).min() < mover.radius + 2.0:  # points 4 apart: 2 of slack
                continue
            return mover
        raise SceneError(f"random movers: no trajectory for mover {k} keeps {scene.clearance:g} plus its size from the "
                         f"start and goal and off the obstacles in {self.tries} draws")


def _obstacle_distance(scene, points: np.ndarray) -> np.ndarray:
    """Distance from each point to the nearest static obstacle (negative inside one)."""
    return scene.clearance_at(points) if len(scene.obstacles) else np.full(len(points), np.inf)


#: ``movers="random"``'s distribution.
RANDOM_MOVERS = MoverDistribution()
