"""SweeperEnv: drive a forward-only unicycle around the CUMCM-2012 obstacles in minimum time."""

from __future__ import annotations

import math
from functools import lru_cache
from pathlib import Path as FilePath
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from sweeper_env import geometry
from sweeper_env.env import optimum
from sweeper_env.env.episode import Command, Episode, Motion, RobotState, episode_summary
from sweeper_env.env.observation import Observation, default_parts, goal_scale, route_part
from sweeper_env.pieces import Line, inside_bounds, motion_piece
from sweeper_env.planner import PlanningError, planner_for
from sweeper_env.planner.potential import TourPotential
from sweeper_env.robot import integrate, speed_limit
from sweeper_env.scene import Scene, SceneError, default_scene, load_scene
from sweeper_env.tasks import get_task, task_points
from sweeper_env.world import World, ray_offsets

#: Starts and goals of the random task are at least this far apart.
MIN_RANDOM_SEPARATION = 50.0
#: Tries before random-task sampling gives up on a scene (it then names the scene's problem).
MAX_DRAWS = 1000
#: Random points are drawn (and checked) this many at a time.
DRAW_BLOCK = 8
#: A curvature action smaller than this is straight: radii beyond 10 / STRAIGHT = 1e7 would only be float
#: noise (a policy's 1e-15), and distances to an arc of radius 1e14 cannot be computed to the clearance.
STRAIGHT = 1e-6


class SweeperEnv(gym.Env):
    """
    ## Description

    A sweeping robot starts at O(0, 0) of an 800 x 800 plane with twelve obstacles (2012 CUMCM problem D)
    and must reach a target, or visit A, B, C and come back, in minimum time. It only drives forward, turns
    on radius >= 10, keeps >= 10 from every obstacle and stays in the square; on a turn of radius rho it
    rolls over above v(rho) = 5 / (1 + exp(10 - 0.1 rho^2)). An exact planner gives the optimum for every
    start, so ``info`` reports how far from it the episode was.

    ## Arguments

    | option | default | meaning |
    |---|---|---|
    | `task` | `"O-A"` | `O-A`, `O-B`, `O-C`, `O-A-B-C-O` (waypoints count only in order), `random` (start and goal drawn at every reset, both >= 10 from obstacles, >= 50 apart) |
    | `scene` | CUMCM-2012 | a `Scene` or a scene file |
    | `obs_mode` | `"flat"` | `"flat"` (one `Box`), `"dict"` (the same entries by name, in the same order) or `"goal"` (Gymnasium-Robotics' `observation` / `achieved_goal` / `desired_goal`, with a sparse reward and `compute_reward`, for HER) |
    | `render_mode` | `None` | `"rgb_array"` (600 x 600) or `"human"` (pygame), `render_fps` 20; works with `RecordVideo` |
    | `control_period` | `0.5` | seconds each action is held |
    | `n_rays` | `32` | lidar rays |
    | `lidar_range` | `200.0` | lidar range |
    | `lidar_fov_deg` | `360.0` | lidar field of view, degrees |
    | `goal_tolerance` | `2.0` | the goal (or waypoint) is reached when the swept motion passes this close (below 50) |
    | `time_limit_factor` | `3.0` | truncation after this many times d0 / 5, plus one U-turn at the tightest legal turn (12.6 s), d0 being the shortest heading-free distance from the start (at least 1) |
    | `terminate_on_violation` | `True` | `False`: violations add to `info["cost"]`, the episode goes on |
    | `speed_limiter` | `False` | `True`: speeds above the rollover limit are clamped (reported as `speed_limited`) |
    | `start_heading` | `None` | `None`: the fastest path's first heading (`"random"` for the random task); `"random"`: uniform over headings whose first 10 units are legal and from which a legal path exists; `(lo, hi)`: the same within that interval of radians; or radians (a heading with no legal path is refused at reset with a `PlanningError`) |
    | `shaping` | `1.0` | weight of the potential-based shaping term (0 turns it off) |
    | `penalty` | `None` | subtracted on a collision, rollover or leaving the square; `None`: the time limit + 1 |
    | `near_penalty` | `0.0` | per second, at the clearance limit, for driving within `near_margin` of it (0 turns it off; `info["reward_terms"]["near"]`) |
    | `near_margin` | `1.0` | width of that band beyond the clearance limit; the cost falls linearly to 0 across it |
    | `safety_margin` | `0.0` | a stricter rule to train under: a motion closer than the clearance + this is a collision, and random starts and headings keep it too (evaluate with 0, the task's rule; the optimum stays the task's) |
    | `field_spacing` | `8.0` | grid spacing of the shaping potential (exact at grid points, bilinear between) |
    | `optimal_time` | `"fastest"` | what `info["optimal_time"]` is: the exact fastest path's time for the episode's start, heading and goal (any task), or the shortest path's |
    | `max_episode_steps` | `None` | also truncate after this many steps, with the episode's summary (the registered ids pass their TimeLimit's count) |
    | `route_hint` | `False` | add the `route` part: bearing (cos, sin) and distance / diagonal of the shortest route's next corner (not the path; `SweeperRandom-v0` turns it on) |

    ## Action Space

    ``Box(-1, 1, (2,))``, held for ``control_period`` seconds and integrated exactly:

    | index | meaning | -1 | +1 |
    |---|---|---|---|
    | 0 | forward speed | 0 | 5 |
    | 1 | curvature (1 / turning radius) | -1/10 (right) | +1/10 (left, counter-clockwise) |

    Actions outside [-1, 1] are clipped, and a curvature action below 1e-6 in size is straight; NaN,
    infinite or non-numeric actions raise ``ValueError``.

    ## Observation Space

    ``obs_mode="flat"`` (default): one ``Box`` of ``12 + n_rays`` entries; ``"dict"``: the same as named
    entries. The parts, in order (:func:`sweeper_env.env.observation.default_parts`):

    | entries | name | meaning |
    |---|---|---|
    | 0-1 | position | x, y scaled from the bounds to [-1, 1] |
    | 2-3 | heading | cos, sin of the heading |
    | 4 | speed | last speed / 5 |
    | 5 | curvature | last curvature / (1/10) |
    | 6 | speed_limit | rollover limit at the last curvature / 5 |
    | 7-11 | goal | next target in the robot frame (forward, left) / diagonal, its distance / diagonal, and the cos, sin of its bearing |
    | 12- | lidar | ranges / ``lidar_range`` over ``lidar_fov_deg`` (0 = touching, 1 = nothing in range) |
    | last 3 | route | with ``route_hint``: the shortest route's next corner, as the goal's 3 last entries |

    ## Rewards

    Minimum time: ``-elapsed`` each step (to the exact moment the goal is reached in the last one), plus
    ``shaping * (d(s) - d(s')) / 5`` with ``d`` the planner's shortest distance-to-go (potential-based, Ng et
    al. 1999, with d = 0 at the goal), and ``-penalty`` when a collision, rollover or leaving the square
    ends the episode. The default penalty exceeds the time limit, so every success returns more than every
    failure. With ``near_penalty`` > 0 (off by default), a step whose swept clearance c comes within
    ``near_margin`` of the limit L (10 + ``safety_margin``) also costs ``near_penalty * elapsed * (1 - (c -
    L) / near_margin)``: a dense signal to keep a berth, which sparse collisions do not give (and which that
    ordering leaves out). Each term of each step is in ``info["reward_terms"]``.

    ## Starting State

    The task's start (O) with zero speed, heading as ``start_heading`` says.
    ``reset(options={"start": (x, y), "heading": rad, "goal": (x, y)})`` overrides them.

    ## Episode End

    Terminated on reaching the goal (the last waypoint, in order, for the tour), on a collision (the swept
    motion comes closer than 10, plus ``safety_margin``, to an obstacle), a rollover or leaving the square; with
    ``terminate_on_violation=False`` violations only add to ``info["cost"]`` (as in Safety-Gymnasium).
    Truncated after ``time_limit_factor * d0 / 5`` plus a U-turn's time, d0 being the shortest heading-free
    distance from the start. Stepping an ended episode raises ``RuntimeError``: call ``reset()``.

    ## Version History

    * v0: initial release.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 20}

    def __init__(
        self,
        task: str = "O-A",
        scene: Scene | str | FilePath | None = None,
        obs_mode: str = "flat",
        render_mode: str | None = None,
        control_period: float = 0.5,
        n_rays: int = 32,
        lidar_range: float = 200.0,
        lidar_fov_deg: float = 360.0,
        goal_tolerance: float = 2.0,
        time_limit_factor: float = 3.0,
        terminate_on_violation: bool = True,
        speed_limiter: bool = False,
        start_heading: float | str | None = None,
        shaping: float = 1.0,
        penalty: float | None = None,
        near_penalty: float = 0.0,
        near_margin: float = 1.0,
        safety_margin: float = 0.0,
        field_spacing: float = 8.0,
        optimal_time: str = "fastest",
        max_episode_steps: int | None = None,
        route_hint: bool = False,
    ):
        self.task = get_task(task)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"unknown render_mode {render_mode!r}; use one of {self.metadata['render_modes']}")
        for name, value in (("control_period", control_period), ("lidar_range", lidar_range),
                            ("goal_tolerance", goal_tolerance), ("field_spacing", field_spacing)):
            _require_number(name, value, positive=True)
        _require_number("time_limit_factor", time_limit_factor, minimum=1.0)
        _require_number("shaping", shaping)
        _require_number("near_penalty", near_penalty, minimum=0.0)
        _require_number("near_margin", near_margin, positive=True)
        _require_number("safety_margin", safety_margin, minimum=0.0)
        _require_number("lidar_fov_deg", lidar_fov_deg, positive=True)
        if lidar_fov_deg > 360:
            raise ValueError(f"lidar_fov_deg must be in (0, 360], got {lidar_fov_deg!r}")
        if goal_tolerance >= MIN_RANDOM_SEPARATION:
            raise ValueError(f"goal_tolerance must be below {MIN_RANDOM_SEPARATION:g}, got {goal_tolerance!r}")
        if isinstance(n_rays, bool) or not isinstance(n_rays, (int, np.integer)) or n_rays < 0:
            raise ValueError(f"n_rays must be a non-negative integer, got {n_rays!r}")
        for name, value in (("terminate_on_violation", terminate_on_violation), ("speed_limiter", speed_limiter),
                            ("route_hint", route_hint)):
            if not isinstance(value, (bool, np.bool_)):
                raise ValueError(f"{name} must be True or False, got {value!r}")
        if isinstance(start_heading, (tuple, list)):
            start_heading = _heading_interval(start_heading)
        elif not (start_heading is None or start_heading == "random"):
            _require_number("start_heading", start_heading, what="None, 'random', (lo, hi) or a heading in radians")
        if penalty is not None:
            _require_number("penalty", penalty, minimum=0.0)
        if optimal_time not in ("fastest", "shortest"):
            raise ValueError(f"optimal_time must be 'fastest' or 'shortest', got {optimal_time!r}")
        if max_episode_steps is not None and (isinstance(max_episode_steps, bool) or not isinstance(max_episode_steps, (int, np.integer)) or max_episode_steps < 1):
            raise ValueError(f"max_episode_steps must be None or a positive integer, got {max_episode_steps!r}")

        self.scene = load_scene(scene) if isinstance(scene, (str, FilePath)) else (scene or default_scene())
        if not isinstance(self.scene, Scene):
            raise ValueError(f"scene must be a Scene, a scene file path or None, got {type(scene).__name__}")
        self.render_mode = render_mode
        self.dt = float(control_period)
        self.n_rays = int(n_rays)
        self.lidar_range = float(lidar_range)
        self.lidar_fov = math.radians(lidar_fov_deg)
        self.goal_tolerance = float(goal_tolerance)
        self.time_limit_factor = float(time_limit_factor)
        self.terminate_on_violation = bool(terminate_on_violation)
        self.speed_limiter = bool(speed_limiter)
        self.start_heading = ("random" if self.task.random else None) if start_heading is None else start_heading
        self.shaping = float(shaping)
        self.penalty = None if penalty is None else float(penalty)
        self.near_penalty, self.near_margin = float(near_penalty), float(near_margin)
        self.safety_margin = float(safety_margin)
        self.field_spacing = float(field_spacing)
        self.optimal_time_kind = optimal_time
        # the registered ids pass their TimeLimit's step count here too, so the env truncates at that same
        # step itself, and the info carries the episode's summary (Gymnasium's TimeLimit adds none)
        self.max_episode_steps = math.inf if max_episode_steps is None else int(max_episode_steps)
        self.v0 = self.scene.max_speed
        self.k_max = 1.0 / self.scene.min_turn_radius
        # a U-turn at the tightest legal radius and speed: the time limit's allowance for a start heading
        self._u_turn = math.pi * self.scene.min_turn_radius / speed_limit(float(self.scene.min_turn_radius), self.v0)
        x0, y0, x1, y1 = self.scene.bounds
        self.diagonal = math.hypot(x1 - x0, y1 - y0)
        #: what the episode counts as a collision: a motion closer than this to an obstacle
        self.clearance_limit = self.scene.clearance + self.safety_margin
        self.planner = planner_for(self.scene)
        self.task_points = None if self.task.random else tuple(task_points(self.scene, self.task.name))
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.route_hint = bool(route_hint)
        self.observation = Observation(default_parts(self.n_rays) + ([route_part()] if self.route_hint else []), obs_mode)
        self._goal_scale = goal_scale(self.scene.bounds)
        if obs_mode == "goal":
            self.compute_reward = self.goal_reward
        self.observation_space = self.observation.space
        self.world: World | None = None
        self._episode: Episode | None = None
        self._state: RobotState | None = None
        self._potential = 0.0
        self._trail: list[tuple[float, float]] = []
        self._renderer = None

    # -- read-only views for agents, renderers and evaluation --------------------------------------------

    @property
    def episode(self) -> Episode:
        """What this episode's reset decided (start, targets, heading, limits, shortest path, optimum)."""
        if self._episode is None:
            raise RuntimeError("no episode yet: call reset()")
        return self._episode

    @property
    def state(self) -> RobotState:
        """The robot's state now (a copy would cost a step; treat it as read-only)."""
        if self._state is None:
            raise RuntimeError("no episode yet: call reset()")
        return self._state

    @property
    def pose(self) -> tuple[float, float, float]:
        """(x, y, heading in radians) of the robot now."""
        return self.state.x, self.state.y, self.state.heading

    @property
    def trail(self) -> list[tuple[float, float]]:
        """The robot's positions at every step of this episode, the start first."""
        return list(self._trail)

    @property
    def optimum(self) -> dict:
        """The fastest path of this episode (its time, length, start heading and pieces)."""
        return self.episode.optimum

    @property
    def lidar_geometry(self) -> tuple[np.ndarray, float]:
        """(ray angles relative to the heading, range) of the lidar."""
        return ray_offsets(self.n_rays, self.lidar_fov), self.lidar_range

    def goal_pair(self) -> tuple[np.ndarray, np.ndarray]:
        """(achieved goal, desired goal) of the goal layout: the position and the next target, scaled."""
        centre, half = self._goal_scale
        st = self.state
        target = self.episode.targets[min(st.stage, len(self.episode.targets) - 1)]
        return (np.array([st.x, st.y]) - centre) / half, (np.asarray(target, float) - centre) / half

    def goal_reward(self, achieved_goal, desired_goal, info) -> np.ndarray:
        """The goal layout's reward, for any batch of (achieved, desired) pairs (HER relabels with it;
        ``compute_reward`` is this method in the goal layout, and absent otherwise, as GoalEnv checkers expect):
        0 where the achieved point is within ``goal_tolerance`` of the desired one, else -control_period
        (time spent), minus the penalty where ``info`` says the step broke a rule (``cost`` > 0) and
        violations end episodes. ``info`` is a dict, or a sequence of dicts, one per pair."""
        achieved, desired = np.asarray(achieved_goal, float), np.asarray(desired_goal, float)
        distance = np.linalg.norm(achieved - desired, axis=-1) * self._goal_scale[1]
        reward = np.where(distance <= self.goal_tolerance + 1e-9, 0.0, -self.dt)
        infos = [info] if isinstance(info, dict) else list(info) if info is not None else []
        if self.terminate_on_violation and infos and len(infos) == reward.size:
            cost = np.array([i.get("cost", 0.0) if isinstance(i, dict) else 0.0 for i in infos]).reshape(reward.shape)
            penalty = np.array([i.get("penalty", 0.0) if isinstance(i, dict) else 0.0 for i in infos]).reshape(reward.shape)
            reward = reward - np.where(cost > 0, penalty, 0.0)
        return reward

    def lidar_ranges(self) -> np.ndarray:
        """Ranges (n_rays,) to the first obstacle or wall along each ray from the robot's pose."""
        st = self.state
        return self.world.lidar(st.x, st.y, st.heading, self.n_rays, self.lidar_range, self.lidar_fov,
                                outside=st.clearance >= 0)

    # -- episode --------------------------------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        self.new_episode(seed=seed, options=options)
        start = self._episode.start
        x, y = float(start[0]), float(start[1])
        here = self.world.clearance(x, y)
        self._state = RobotState(x, y, self._episode.heading, clearance=here, min_clearance=here)
        # gym.make's TimeLimit truncates at the registered max_episode_steps; truncating here at the same
        # step carries the episode's summary along (TimeLimit itself adds none)
        self._potential = self._episode.distance_to_go.at(x, y, 0)
        self._trail = [(x, y)]
        info = {"elapsed_time": 0.0, "distance": 0.0, "clearance": self._state.min_clearance, "cost": 0.0,
                "start": (x, y), "start_heading": self._episode.heading, "goal": tuple(self._episode.goal),
                "start_distance": self._episode.start_distance}
        if self.render_mode == "human":
            self.render()
        return self.observation.observe(self), info

    def new_episode(self, seed: int | None = None, options: dict[str, Any] | None = None) -> Episode:
        """Seed (if given) and draw the next episode, without placing the robot or observing: what reset
        does first. A batched stepper (:class:`SweeperVectorEnv`) uses its two halves,
        :meth:`draw_episode` and :meth:`finish_episode`, to build many episodes' potentials at once."""
        self._episode = self.finish_episode(self.draw_episode(seed, options))
        return self._episode

    def draw_episode(self, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple:
        """Seed (if given) and draw the next episode's points and start heading: (points, heading, source)."""
        super().reset(seed=seed)
        if self.world is None:
            self.world = self.new_world()  # static obstacles: nothing in the world changes between episodes
        options = dict(options or {})
        unknown = set(options) - {"start", "heading", "goal"}
        if unknown:
            raise ValueError(f"unknown reset options {sorted(unknown)}; use 'start', 'heading', 'goal'")
        points = list(self.task_points) if self.task_points is not None else None
        start = self.scene.check_point(options["start"], "start") if "start" in options else None
        goal = self.scene.check_point(options["goal"], "goal") if "goal" in options else None
        if points is None:
            points = self._random_points(start, goal)
        else:
            points[0] = points[0] if start is None else start
            points[-1] = points[-1] if goal is None else goal
        if np.hypot(*(points[-1] - points[0])) < 1e-9 and len(points) == 2:
            raise ValueError(f"start and goal coincide at {tuple(points[0])}")
        heading = options.get("heading", self.start_heading)
        if isinstance(heading, (tuple, list)):  # an interval, the env's own or a reset option's
            heading, source = self._heading_within(points, _heading_interval(heading), redraw_start=self.task.random and start is None,
                                                   goal=goal), "random"
        elif heading == "random":
            heading, source = self._random_heading(points[0]), "random"
        elif heading is None:
            heading, source = float(optimum.fastest(self.scene, points, None)["start_heading"]), "optimum"
        else:
            _require_number("reset option 'heading'", heading, what="a heading in radians or 'random'")
            heading, source = math.remainder(float(heading), 2 * math.pi), "given"
            try:  # a heading someone chose must have a path; drawn ones are checked cheaply (see below)
                optimum.shortest(self.scene, points, heading)
            except PlanningError as exc:
                raise PlanningError(f"reset: start heading {heading:g} rad has no legal path ({exc})") from None
        return points, heading, source

    def finish_episode(self, drawn: tuple, potential: TourPotential | None = None) -> Episode:
        """The Episode of drawn (points, heading, source), with its shaping potential (built here unless
        given), time limit and penalty."""
        points, heading, source = drawn
        potential = potential or self.shared_potential(points) or self.new_potential(points)
        start_distance = potential.at(points[0][0], points[0][1], 0)
        time_limit = self.time_limit_factor * start_distance / self.v0 + self._u_turn
        # None: one more than the time limit. A success returns -T + d0/v0 >= -limit + d0/v0 and a failure
        # at most d0/v0 - penalty, so every success beats every failure from the same start.
        penalty = self.penalty if self.penalty is not None else time_limit + 1.0
        return Episode(self.scene, tuple(points), heading, source, time_limit, penalty, potential, start_distance)

    def shared_potential(self, points: list[np.ndarray]) -> TourPotential | None:
        """The fixed task's potential, shared by all its episodes, when ``points`` are the task's own."""
        if self.task_points is not None and all(np.array_equal(a, b) for a, b in zip(points, self.task_points)):
            key = tuple(map(tuple, np.round(np.asarray(points, float), 12)))
            return _task_potential(self.scene, key, self.field_spacing)
        return None

    def new_world(self) -> World:
        """The scene's Pymunk world, measuring motions exactly as far as the near band reaches."""
        return World(self.scene, near=self.safety_margin + self.near_margin)

    def new_potential(self, points: list[np.ndarray], legs: list | None = None) -> TourPotential:
        """A potential of its own for drawn (or moved) points: a few tenths of a millisecond to build (its
        targets' ``legs`` may come prebuilt, many at once); the grid behind it is the scene's, shared."""
        key = tuple(map(tuple, np.round(np.asarray(points, float), 12)))
        return TourPotential(planner_for(self.scene).departures(self.field_spacing), points, _leg_lengths(self.scene, key), legs)

    def _random_points(self, start, goal) -> list[np.ndarray]:
        """The random task's start and goal: those given, the others drawn uniformly among legal points,
        at least MIN_RANDOM_SEPARATION apart (two given points are taken as they are)."""
        if start is not None and goal is not None:
            return [start, goal]
        lo, hi = self.scene.bounds[:2], self.scene.bounds[2:]
        for _ in range(MAX_DRAWS // DRAW_BLOCK):
            # candidates come a block at a time: one clearance query for the block, taken in order
            block = self.np_random.uniform(lo, hi, (DRAW_BLOCK, 2))
            for p in block[self.scene.clearance_at(block) >= self.clearance_limit]:
                if start is None and goal is None:
                    start = p  # the first legal point is the start; the goal is drawn next
                elif np.hypot(*(p - (start if goal is None else goal))) >= MIN_RANDOM_SEPARATION:
                    return [start, p] if goal is None else [p, goal]
        raise SceneError(f"random task: no legal start and goal at least {MIN_RANDOM_SEPARATION:g} apart in "
                         f"{MAX_DRAWS} draws; does the scene leave room beyond the clearance {self.clearance_limit:g}?")

    def _heading_within(self, points: list, interval: tuple[float, float], redraw_start: bool, goal) -> float:
        """A random heading in ``interval`` from ``points[0]``; where a drawn start has none (an obstacle ahead
        across the whole interval), the start is drawn again (``points`` is updated), a few times at most."""
        tries = DRAW_BLOCK if redraw_start else 1
        for attempt in range(tries):
            try:
                return self._random_heading(points[0], interval)
            except SceneError:
                if attempt == tries - 1:
                    raise
                points[:] = self._random_points(None, goal)

    def _random_heading(self, start: np.ndarray, interval: tuple[float, float] = (-math.pi, math.pi)) -> float:
        """A heading drawn uniformly in ``interval`` among those whose first 10 units straight ahead are legal.

        A full path check would cost a shortest-path query per draw (2 ms); this one costs a swept-disc
        query, and on the CUMCM scene 1 heading in 1,000 that pass it has no legal path (the episode then
        reports no optimum).
        """
        for _ in range(MAX_DRAWS):
            h = math.remainder(float(self.np_random.uniform(*interval)), 2 * math.pi)
            end = start + self.scene.min_turn_radius * np.array([math.cos(h), math.sin(h)])
            if self.scene.inside_bounds(end[None])[0] and self.world.motion_clearance(Line(start, end)) >= self.clearance_limit:
                return h
        within = "" if interval == (-math.pi, math.pi) else f" in [{interval[0]:g}, {interval[1]:g}]"
        raise SceneError(f"no heading{within} from start {tuple(start)} leaves 10 units of legal straight line "
                         f"({MAX_DRAWS} draws)")

    # -- step: action -> motion -> state -> reward -> termination -> info ------------------------------

    def step(self, action):
        st = self.state
        if st.done:
            raise RuntimeError("step() after the episode ended (terminated or truncated): call reset() first")
        aimed = self.episode.targets[st.stage]  # the goal this step drives at (HER's desired goal)
        motion = self._simulate(self._apply_action(action))
        reached_goal = self._advance(motion)
        terms = self._reward_terms(motion, reached_goal)
        terminated, truncated, cause = self._termination(motion, reached_goal)
        if cause is not None and cause not in ("goal", "time_limit"):
            terms["penalty"] = -self.episode.penalty
        st.done = terminated or truncated
        info = self._info(motion, terms, cause)
        if self.render_mode == "human":
            self.render()
        obs = self.observation.observe(self)
        if self.observation.layout == "goal":  # the sparse reward HER recomputes: (achieved next, desired now)
            info["penalty"] = self.episode.penalty
            centre, half = self._goal_scale
            desired = (np.asarray(aimed, float) - centre) / half
            return obs, float(self.goal_reward(obs["achieved_goal"], desired, info)), terminated, truncated, info
        return obs, float(sum(terms.values())), terminated, truncated, info

    def _apply_action(self, action) -> Command:
        """Decode (speed, curvature) from [-1, 1]^2 and apply the rollover limit (or the limiter)."""
        a0, a1 = _decode(action)
        speed = (a0 + 1.0) * 0.5 * self.v0
        curvature = a1 * self.k_max
        limit = speed_limit(1.0 / abs(float(curvature)), self.v0) if curvature != 0.0 else self.v0
        rollover = speed > limit * (1.0 + 1e-9)
        if rollover and self.speed_limiter:
            return Command(limit, curvature, limit, True, False)
        return Command(speed, curvature, limit, False, rollover)

    def _simulate(self, cmd: Command) -> Motion:
        """Drive the command for one period, stopping where the next target is reached; check the motion."""
        st = self.state
        length = cmd.speed * self.dt
        target = self.episode.targets[st.stage]
        reach = geometry.first_within((st.x, st.y), st.heading, cmd.curvature, length, target, self.goal_tolerance)
        moved = length if reach is None else reach
        piece = motion_piece(st.x, st.y, st.heading, cmd.curvature, moved)
        clearance = self.world.motion_clearance(piece) if piece is not None else math.inf
        elapsed = moved / cmd.speed if cmd.speed > 0 else self.dt
        end = integrate(st.x, st.y, st.heading, cmd.speed, cmd.curvature, elapsed) if cmd.speed > 0 else (st.x, st.y, st.heading)
        return Motion(cmd, piece, moved, elapsed, clearance, reach is not None,
                      collision=clearance < self.clearance_limit - 1e-9,
                      out_of_bounds=piece is not None and not inside_bounds(piece, self.scene.bounds), end=end)

    def _advance(self, motion: Motion) -> bool:
        """Move the robot and book the step; returns whether the last target was reached."""
        st = self.state
        st.steps += 1
        st.x, st.y, st.heading = motion.end
        st.speed, st.curvature = motion.command.speed, motion.command.curvature
        st.time += motion.elapsed
        st.distance += motion.moved
        st.clearance = self.world.clearance(st.x, st.y)
        st.min_clearance = min(st.min_clearance, st.clearance, motion.clearance)
        st.cost += motion.cost
        self._trail.append((st.x, st.y))
        if motion.reached and not (motion.violation and self.terminate_on_violation):
            st.stage += 1
        return st.stage == len(self.episode.targets)

    def _reward_terms(self, motion: Motion, reached_goal: bool) -> dict[str, float]:
        """Named reward terms: time spent, potential-based shaping (the penalty is set on termination)."""
        st = self.state
        if reached_goal:
            potential = 0.0
        else:
            potential = self.episode.distance_to_go.at(st.x, st.y, min(st.stage, len(self.episode.targets) - 1))
            if not math.isfinite(potential):  # inside a margin there is no path: never reward that
                potential = self._potential + motion.moved
        terms = {"time": -motion.elapsed, "shaping": self.shaping * (self._potential - potential) / self.v0,
                 "near": -self.near_cost(motion.clearance, motion.elapsed), "penalty": 0.0}
        self._potential = potential
        return terms

    def near_cost(self, clearance, elapsed):
        """``near_penalty`` x time x how deep a step's swept clearance reaches into the ``near_margin`` band
        (scalars or arrays; 0 with ``near_penalty`` 0 or an infinite clearance)."""
        if self.near_penalty == 0.0:  # the default: nothing to compute on every step
            return 0.0 if np.ndim(elapsed) == 0 else np.zeros(np.shape(elapsed))
        depth = np.clip(1.0 - (np.asarray(clearance, float) - self.clearance_limit) / self.near_margin, 0.0, 1.0)
        cost = self.near_penalty * np.asarray(elapsed, float) * depth
        return float(cost) if np.ndim(cost) == 0 else cost

    def _termination(self, motion: Motion, reached_goal: bool) -> tuple[bool, bool, str | None]:
        """(terminated, truncated, cause); cause None while the episode goes on."""
        if motion.violation and self.terminate_on_violation:
            cause = "collision" if motion.collision else ("rollover" if motion.command.rollover else "out_of_bounds")
            return True, False, cause
        if reached_goal:
            return True, False, "goal"
        if self.state.time >= self.episode.time_limit - 1e-9 or self.state.steps >= self.max_episode_steps:
            return False, True, "time_limit"
        return False, False, None

    def _info(self, motion: Motion, terms: dict, cause: str | None) -> dict:
        st = self.state
        cmd = motion.command
        info = {"elapsed_time": st.time, "distance": st.distance, "clearance": st.clearance, "speed": cmd.speed,
                "speed_limit": float(cmd.limit), "speed_limited": cmd.limited, "cost": motion.cost,
                "reward_terms": terms, "stage": st.stage, "is_success": False}
        if cause is not None:
            info.update(self._summary(cause))
        return info

    def _summary(self, cause: str) -> dict:
        return episode_summary(self.state, self.episode, cause, self.optimal_time_kind)

    # -- rendering ------------------------------------------------------------------------------------

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        if self._renderer is None:
            from sweeper_env.env.render import Renderer  # pygame only when rendering

            self._renderer = Renderer(self.scene, self.render_mode, self.metadata["render_fps"])
        return self._renderer.draw(self)

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __getstate__(self):
        state = self.__dict__.copy()
        state["_renderer"] = None  # pygame surfaces do not pickle; a copy draws afresh
        return state


def _require_number(name: str, value, positive: bool = False, minimum: float | None = None, what: str | None = None):
    """Refuse anything but a finite real number (bools and strings included), naming the option."""
    ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))
    ok = ok and math.isfinite(float(value))
    if ok and positive:
        ok = value > 0
    if ok and minimum is not None:
        ok = value >= minimum
    if not ok:
        want = what or ("a positive number" if positive else f"a number >= {minimum:g}" if minimum is not None else "a finite number")
        raise ValueError(f"{name} must be {want}, got {value!r}")


def _decode(action) -> tuple[float, float]:
    """The two action entries as floats; refuses anything else (wrong size, NaN, complex, text, bools)."""
    a = np.asarray(action)
    if a.dtype.kind not in "fiu" or a.size != 2:
        raise ValueError(f"action must be 2 real numbers (speed, curvature), got {action!r}")
    a0, a1 = (float(v) for v in a.ravel())
    if not (math.isfinite(a0) and math.isfinite(a1)):
        raise ValueError(f"action must be finite, got {action!r}")
    a1 = 0.0 if abs(a1) < STRAIGHT else a1
    return min(max(a0, -1.0), 1.0), min(max(a1, -1.0), 1.0)


@lru_cache(maxsize=64)
def _leg_lengths(scene: Scene, points: tuple) -> list[float]:
    """Shortest heading-free lengths of a tour's legs after the first (what is left once a leg is done)."""
    pts = [np.array(p) for p in points]
    return [planner_for(scene).shortest(a, b).length for a, b in zip(pts[1:], pts[2:])]


@lru_cache(maxsize=16)
def _task_potential(scene: Scene, points: tuple, spacing: float) -> TourPotential:
    """A fixed task's potential, shared by its environments (its grid values fill in as they are visited)."""
    return TourPotential(planner_for(scene).departures(spacing), [np.array(p) for p in points], _leg_lengths(scene, points))


def _heading_interval(value) -> tuple[float, float]:
    """A ``start_heading`` interval (lo, hi) of radians as floats, lo < hi <= lo + 2 pi; refused otherwise."""
    if len(value) != 2:
        raise ValueError(f"start_heading as an interval is (lo, hi) in radians, got {value!r}")
    for x in value:
        _require_number("start_heading", x, what="(lo, hi) of finite radians")
    lo, hi = float(value[0]), float(value[1])
    if not lo < hi <= lo + 2 * math.pi:
        raise ValueError(f"start_heading (lo, hi) needs lo < hi <= lo + 2 pi, got {value!r}")
    return lo, hi
