"""Episodes: what a reset draws (start, targets, heading) and what it fixes (time limit, penalty, potential).

:class:`EpisodeSampler` holds no random state of its own: every draw takes the generator of the env or
sub-env it is for, so a sub-env seeded s plays exactly the episodes of a single env seeded s. It validates
reset options, draws legal starts and goals for the random task, draws or checks start headings, and
builds the :class:`~sweeper_env.env.episode.Episode` with its shaping potential.
"""

from __future__ import annotations

import math
from functools import lru_cache
from pathlib import Path as FilePath
from typing import Any

import numpy as np

from sweeper_env.env import optimum
from sweeper_env.env.config import MIN_RANDOM_SEPARATION, EnvConfig, heading_interval, require_number
from sweeper_env.env.episode import Episode
from sweeper_env.planner import PlanningError, planner_for
from sweeper_env.planner.potential import GoalPotential, TourPotential
from sweeper_env.scene import HELD_OUT_SEED, Scene, SceneError, load_scene
from sweeper_env.scene.movers import RANDOM_MOVERS, check_movers
from sweeper_env.tasks import task_points
from sweeper_env.world import World

#: Tries before random-task sampling gives up on a scene (it then names the scene's problem).
MAX_DRAWS = 1000
#: Random points are drawn (and checked) this many at a time.
DRAW_BLOCK = 8
#: The reset options an episode takes (``scene_seed`` and ``scene``: :func:`choose_scene`).
RESET_OPTIONS = ("start", "heading", "goal", "scene_seed", "scene", "movers")


class Drawn(tuple):
    """(points, heading, heading source): what a draw decides before the potential is built; its ``movers``
    are the episode's moving obstacles (empty without)."""

    def __new__(cls, points, heading, source, movers: tuple = ()):
        drawn = super().__new__(cls, (points, heading, source))
        drawn.movers = movers
        return drawn


class EpisodeSampler:
    """Draws and finishes the episodes of one configuration in one world (shared by all its sub-envs)."""

    def __init__(self, config: EnvConfig, world: World):
        self.config = config
        self.scene: Scene = config.scene
        self.world = world
        self.planner = planner_for(self.scene)
        self.task = config.task_spec
        self.task_points = None if self.task.random else tuple(task_points(self.scene, self.task.name))
        # a drawn scene serves an episode or two: one Dijkstra per goal, not the all-pairs table of a fixed scene
        self.departures = self.planner.departures(config.field_spacing, all_pairs=config.scenes is None)

    @property
    def n_targets(self) -> int:
        return 1 if self.task_points is None else len(self.task_points) - 1

    def draw(self, rng: np.random.Generator, options: dict[str, Any] | None = None) -> Drawn:
        """The next episode's points and start heading, drawn with ``rng``: (points, heading, source)."""
        return self.draw_many([rng], options)[0]

    def draw_many(self, rngs: list[np.random.Generator], options: dict[str, Any] | None = None) -> list[Drawn]:
        """The next episodes of as many sub-envs, each drawn with its own generator (so exactly what
        :meth:`draw` gives with it), their legality checks batched: a vector env's reset."""
        options = dict(options or {})
        unknown = set(options) - set(RESET_OPTIONS)
        if unknown:
            raise ValueError(f"unknown reset options {sorted(unknown)}; use {', '.join(map(repr, RESET_OPTIONS))}")
        start = self.scene.check_point(options["start"], "start") if "start" in options else None
        goal = self.scene.check_point(options["goal"], "goal") if "goal" in options else None
        if self.task_points is None:
            all_points = self._random_points(rngs, start, goal)
        else:
            points = list(self.task_points)
            points[0] = points[0] if start is None else start
            points[-1] = points[-1] if goal is None else goal
            all_points = [list(points) for _ in rngs]
        for points in all_points:
            if np.hypot(*(points[-1] - points[0])) < 1e-9 and len(points) == 2:
                raise ValueError(f"start and goal coincide at {tuple(points[0])}")
        heading = options.get("heading", self.config.start_heading)
        if isinstance(heading, (tuple, list)):  # an interval, the env's own or a reset option's
            headings = self._headings_within(rngs, all_points, heading_interval(heading),
                                             redraw_start=self.task.random and start is None, goal=goal)
            sources = ["random"] * len(rngs)
        elif heading == "random":
            headings = self._random_headings(rngs, all_points, raise_if_none=True)
            sources = ["random"] * len(rngs)
        elif heading is None:
            headings = [float(optimum.fastest(self.scene, points, None)["start_heading"]) for points in all_points]
            sources = ["optimum"] * len(rngs)
        else:
            require_number("reset option 'heading'", heading, what="a heading in radians or 'random'")
            heading = math.remainder(float(heading), 2 * math.pi)
            for points in all_points:
                try:  # a heading someone chose must have a path; drawn ones are checked cheaply (see below)
                    optimum.shortest(self.scene, points, heading)
                except PlanningError as exc:
                    raise PlanningError(f"reset: start heading {heading:g} rad has no legal path ({exc})") from None
            headings, sources = [heading] * len(rngs), ["given"] * len(rngs)
        return [Drawn(points, h, source, self._movers(rng, points, options.get("movers")))
                for rng, points, h, source in zip(rngs, all_points, headings, sources)]

    def _movers(self, rng: np.random.Generator, points: list, given) -> tuple:
        """The episode's movers: the reset option's specs, the config's, or K drawn with ``rng`` (after the points
        and heading, so the same seed gives the same episode with or without them)."""
        cfg = self.config
        if given is not None:
            if not cfg.has_movers:
                raise ValueError("reset option 'movers' needs an env built with movers (movers='random' or a list of "
                                 "specs; the info keys and the observation are fixed when the env is built)")
            try:
                return check_movers(given, self.scene.bounds)
            except SceneError as exc:
                raise ValueError(f"reset option 'movers': {exc}") from None
        if not cfg.has_movers:
            return ()
        if cfg.movers != "random":
            return cfg.movers
        return RANDOM_MOVERS.draw(rng, cfg.n_movers, self.scene, list(points), self.world.clearances)

    def finish(self, drawn: Drawn, potential: TourPotential | None = None) -> Episode:
        """The Episode of drawn (points, heading, source), with its shaping potential (built here unless
        given), time limit and penalty."""
        cfg = self.config
        points, heading, source = drawn
        potential = potential or self.shared_potential(points) or self.new_potential(points)
        start_distance = potential.at(points[0][0], points[0][1], 0)
        time_limit = cfg.time_limit_factor * start_distance / cfg.v0 + cfg.u_turn
        # None: one more than the time limit. A success returns -T + d0/v0 >= -limit + d0/v0 and a failure
        # at most d0/v0 - penalty, so every success beats every failure from the same start.
        penalty = cfg.penalty if cfg.penalty is not None else time_limit + 1.0
        return Episode(self.scene, tuple(points), heading, source, time_limit, penalty, potential, start_distance,
                       getattr(drawn, "movers", ()))

    def shared_potential(self, points: list[np.ndarray]) -> TourPotential | None:
        """The fixed task's potential, shared by all its episodes, when ``points`` are the task's own."""
        if self.task_points is not None and all(np.array_equal(a, b) for a, b in zip(points, self.task_points)):
            return _task_potential(self.scene, _point_key(points), self.config.field_spacing)
        return None

    def new_potential(self, points: list[np.ndarray], legs: list[GoalPotential] | None = None) -> TourPotential:
        """A potential of its own for drawn (or moved) points: a few tenths of a millisecond to build (its
        targets' ``legs`` may come prebuilt, many at once); the grid behind it is the scene's, shared."""
        later = _leg_lengths(self.scene, _point_key(points)) if len(points) > 2 else []  # a single leg has none
        return TourPotential(self.departures, points, later, legs)

    def _random_points(self, rngs: list, start, goal) -> list[list[np.ndarray]]:
        """The random task's start and goal for each generator: those given, the others drawn uniformly among
        legal points, at least MIN_RANDOM_SEPARATION apart (two given points are taken as they are).

        Candidates come a block at a time per generator, taken in order; one clearance query serves the
        blocks of every generator still drawing."""
        if start is not None and goal is not None:
            return [[start, goal] for _ in rngs]
        limit = self.config.clearance_limit
        lo = np.array(self.scene.bounds[:2], float)
        span = np.array(self.scene.bounds[2:], float) - lo
        n = len(rngs)
        out: list = [None] * n
        # the point each draw's next candidates keep their distance from: the given one, or the start drawn
        ref = np.zeros((n, 2)) if start is None and goal is None else np.tile(start if goal is None else goal, (n, 1))
        has_ref = np.full(n, start is not None or goal is not None)
        pending = np.arange(n)
        for _ in range(MAX_DRAWS // DRAW_BLOCK):
            if not len(pending):
                return out
            blocks = np.stack([uniform(rngs[k], lo, span, (DRAW_BLOCK, 2)) for k in pending])
            legal = (self.scene.clearance_at(blocks.reshape(-1, 2)) >= limit).reshape(len(pending), DRAW_BLOCK)
            after = np.full(legal.shape, -1)  # a candidate counts after this index in its block
            new = ~has_ref[pending] & legal.any(axis=1)  # the first legal point is the start
            rows = np.flatnonzero(new)
            first = legal[rows].argmax(axis=1)
            ref[pending[rows]], after[rows] = blocks[rows, first], first[:, None]
            has_ref[pending[rows]] = True
            r = ref[pending]
            far = np.hypot(blocks[..., 0] - r[:, None, 0], blocks[..., 1] - r[:, None, 1]) >= MIN_RANDOM_SEPARATION
            ok = legal & far & has_ref[pending][:, None] & (np.arange(DRAW_BLOCK)[None] > after)
            done = ok.any(axis=1)
            for row in np.flatnonzero(done):
                k, p = pending[row], blocks[row, ok[row].argmax()]
                out[k] = [ref[k].copy(), p] if goal is None else [p, goal]
            pending = pending[~done]
        if not len(pending):
            return out
        raise SceneError(f"random task: no legal start and goal at least {MIN_RANDOM_SEPARATION:g} apart in "
                         f"{MAX_DRAWS} draws; does the scene leave room beyond the clearance {limit:g}?")

    def _headings_within(self, rngs: list, all_points: list, interval: tuple[float, float], redraw_start: bool,
                         goal) -> list[float]:
        """A random heading in ``interval`` from each ``points[0]``; where a drawn start has none (an obstacle
        ahead across the whole interval), the start is drawn again (``points`` is updated), a few times at most."""
        headings = self._random_headings(rngs, all_points, interval, raise_if_none=not redraw_start)
        for attempt in range(1, DRAW_BLOCK):
            again = [k for k, h in enumerate(headings) if h is None]
            if not again:
                break
            for k, points in zip(again, self._random_points([rngs[k] for k in again], None, goal)):
                all_points[k][:] = points
            last = attempt == DRAW_BLOCK - 1
            for k, h in zip(again, self._random_headings([rngs[k] for k in again], [all_points[k] for k in again],
                                                         interval, raise_if_none=last)):
                headings[k] = h
        return headings

    def _random_headings(self, rngs: list, all_points: list, interval: tuple[float, float] = (-math.pi, math.pi),
                         raise_if_none: bool = True) -> list[float | None]:
        """For each generator a heading drawn uniformly in ``interval`` among those whose first 10 units
        straight ahead from ``points[0]`` are legal and from which the planner finds a legal path to
        ``points[1]`` (the first target): every drawn episode can be won, and has its yardstick. Where
        MAX_DRAWS headings fail, None (or a SceneError naming the start, with ``raise_if_none``).

        The swept-disc check of the first 10 units is cheap and rejects most bad headings (one batched query
        for every generator still drawing); the path check (:meth:`~sweeper_env.planner.Planner.reachable`)
        settles the rest. It is needed only where neither turning circle is legal whole (7 % of the random
        task's draws on the CUMCM scene): where one is, the robot can turn on it to any heading, and the planner
        always finds a path (``tests/test_reliability.py`` checks this on thousands of draws near obstacles and
        walls). The goal's node distances answer most of those checks (a path the planner's query surely
        holds, :func:`~sweeper_env.planner.potential.reaches_from`); the full query decides the others.
        """
        limit = self.config.clearance_limit
        r = self.scene.min_turn_radius
        x0, y0, x1, y1 = self.scene.bounds
        starts = np.array([points[0] for points in all_points], float).reshape(-1, 2)
        lo, span = float(interval[0]), float(interval[1]) - float(interval[0])
        out: list = [None] * len(rngs)
        pending = np.arange(len(rngs))
        for _ in range(MAX_DRAWS):
            if not len(pending):
                return out
            h = [math.remainder(uniform(rngs[k], lo, span), 2 * math.pi) for k in pending]
            u = np.array([(math.cos(a), math.sin(a)) for a in h])
            start = starts[pending]
            end = start + r * u
            ok = self.scene.inside_bounds(end) & (self.world.segment_clearances(start, end) >= limit)
            # the turning circles' centres, left and right of the heading (start + r (-u_y, u_x), start + r (u_y,
            # -u_x)): a circle is legal whole where its centre is a radius clear of obstacles and walls
            ru = r * u
            centres = np.concatenate([start[:, None] + ru[:, None, ::-1] * [-1.0, 1.0], start[:, None] + ru[:, None, ::-1] * [1.0, -1.0]], 1)
            cx, cy = centres[..., 0], centres[..., 1]
            walls = np.minimum(np.minimum(cx - x0, x1 - cx), np.minimum(cy - y0, y1 - cy))
            whole = (self.world.clearances(centres.reshape(-1, 2)).reshape(-1, 2) >= self.scene.clearance + r) & (walls >= r)
            for row in np.flatnonzero(ok & ~(whole[:, 0] | whole[:, 1])):  # facing a wall or a margin up close: both circles cut
                k = pending[row]
                ok[row] = self.planner.reachable(starts[k], all_points[k][1], h[row], self.departures)
            for row in np.flatnonzero(ok).tolist():
                out[pending[row]] = h[row]
            pending = pending[~ok]
        if len(pending) and raise_if_none:
            within = "" if interval == (-math.pi, math.pi) else f" in [{interval[0]:g}, {interval[1]:g}]"
            raise SceneError(f"no heading{within} from start {tuple(starts[pending[0]])} leaves 10 units of legal "
                             f"straight line and a legal path ({MAX_DRAWS} draws)")
        return out


def uniform(rng: np.random.Generator, low, span, size=None):
    """``rng.uniform(low, low + span, size)``, the same numbers from the same stream (numpy's uniform is
    ``low + (high - low) * next_double``), without the argument handling that makes it 30 us a call."""
    return low + span * (rng.random() if size is None else rng.random(size))


def choose_scene(config: EnvConfig, rng: np.random.Generator, options: dict[str, Any] | None) -> tuple[int, Scene]:
    """The next episode's (scene seed, scene): the reset option ``scene`` (a Scene or a scene file, on a random
    task; seed -1), else under a scene distribution the option ``scene_seed`` (any seed, held-out ones
    included) or a seed drawn with ``rng`` from the training range [0, HELD_OUT_SEED), else the config's one
    scene (seed -1)."""
    options = options or {}
    seed, given = options.get("scene_seed"), options.get("scene")
    if given is not None:
        if seed is not None:
            raise ValueError("reset options 'scene' and 'scene_seed' both name the episode's scene: give one")
        if not config.task_spec.random:
            raise ValueError(f"reset option 'scene': task {config.task!r} visits the named points of its own scene; "
                             f"another scene takes a random task")
        scene = given if isinstance(given, Scene) else _scene_file(str(given)) if isinstance(given, (str, FilePath)) else None
        if scene is None:
            raise ValueError(f"reset option 'scene' must be a Scene or a scene file, got {type(given).__name__}")
        if (scene.bounds, scene.clearance, scene.max_speed, scene.min_turn_radius) != (
                config.scene.bounds, config.scene.clearance, config.scene.max_speed, config.scene.min_turn_radius):
            raise ValueError(f"reset option 'scene': {scene.name!r} has other bounds, clearance or robot than the env's "
                             f"scene (the observation's scales and the limits are the env's): build an env on it instead")
        return -1, scene
    if config.scenes is None:
        if seed is not None:
            raise ValueError("reset option 'scene_seed' needs a scene distribution (scene='random', or the "
                             "sweeper_env/SweeperScenes-v0 id); this env has one scene")
        return -1, config.scene
    if seed is None:
        seed = int(rng.integers(HELD_OUT_SEED))
    scene = config.scenes.draw(seed)  # which checks the seed (a SceneError, a ValueError, names it)
    return int(seed), scene


@lru_cache(maxsize=16)
def _scene_file(path: str) -> Scene:
    return load_scene(path)


def _point_key(points) -> tuple:
    return tuple(map(tuple, np.round(np.asarray(points, float), 12)))


@lru_cache(maxsize=64)
def _leg_lengths(scene: Scene, points: tuple) -> list[float]:
    """Shortest heading-free lengths of a tour's legs after the first (what is left once a leg is done)."""
    pts = [np.array(p) for p in points]
    return [planner_for(scene).shortest(a, b).length for a, b in zip(pts[1:], pts[2:])]


@lru_cache(maxsize=16)
def _task_potential(scene: Scene, points: tuple, spacing: float) -> TourPotential:
    """A fixed task's potential, shared by its environments (its grid values fill in as they are visited)."""
    return TourPotential(planner_for(scene).departures(spacing), [np.array(p) for p in points], _leg_lengths(scene, points))
