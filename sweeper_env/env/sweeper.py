"""SweeperEnv: drive a forward-only unicycle around the CUMCM-2012 obstacles in minimum time."""

from __future__ import annotations

from pathlib import Path as FilePath
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from sweeper_env.env.config import EnvConfig
from sweeper_env.env.core import SweeperCore
from sweeper_env.env.episode import Cause, Episode, RobotState
from sweeper_env.env.observation import EXTRA_PARTS, Observation, default_parts, lidar_rate_part, movers_part, route_part
from sweeper_env.env.sampler import choose_scene
from sweeper_env.env.rules import STRAIGHT
from sweeper_env.scene import Scene, SceneDistribution
from sweeper_env.world import ray_offsets

__all__ = ["SweeperEnv", "STRAIGHT"]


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
    | `task` | `"O-A"` | `O-A`, `O-B`, `O-C`, `O-A-B-C-O` (waypoints count only in order), `random` (start and goal drawn at every reset, both >= 10 from obstacles, >= 50 apart); `scenes`, `scenes-dense`: random on a new seeded scene at every reset (`scene="random"`, `"random-dense"`); `moving`: random among moving obstacles (`movers="random"`) |
    | `scene` | CUMCM-2012 | a `Scene`, a scene file, or a scene distribution: `"random"` (a new seeded scene at every reset: 10-14 convex polygons, rectangles and discs in 800 x 800, the CUMCM scene's density, every passage >= 10 wide), `"random-dense"` (20-26 smaller obstacles, passages >= 2 wide) or a `SceneDistribution`; a distribution takes a random task |
    | `scene_params` | `None` | with a distribution: its parameters changed, e.g. `{"n_obstacles": [5, 8], "radius": [20, 60], "kinds": [polygon, rectangle, circle weights], "min_gap": 4}` |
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
    | `near_penalty` | `0.0` | per second, at the clearance limit, for driving within `near_margin` of it (0 turns it off; `info["reward_near"]`) |
    | `near_margin` | `1.0` | width of that band beyond the clearance limit; the cost falls linearly to 0 across it |
    | `safety_margin` | `0.0` | a stricter rule to train under: a motion closer than the clearance + this is a collision, and random starts and headings keep it too (evaluate with 0, the task's rule; the optimum stays the task's) |
    | `field_spacing` | `8.0` | grid spacing of the shaping potential (exact at grid points, bilinear between) |
    | `optimal_time` | `"fastest"` | what `info["optimal_time"]` is: the exact fastest path's time for the episode's start, heading and goal (any task), or the shortest path's |
    | `max_episode_steps` | `None` | also truncate after this many steps, with the episode's summary (the registered ids set none: an episode ends at its own time limit) |
    | `route_hint` | `False` | add the `route` part: bearing (cos, sin) and distance / diagonal of the shortest route's next corner (not the path; `SweeperRandom-v0` turns it on) |
    | `movers` | `None` | moving obstacles: `"random"` (`n_movers` drawn at every reset: discs and convex polygons on segments, circles and closed polylines, 1-3 units/s, their trajectories >= 10 plus their size from the start and goal), a list of mover specs (`{"shape": "disc", "radius": 12, "path": "segment", "points": [[x, y], [x, y]], "speed": 2, "phase": 0}`; `docs/moving.md`), or `None`: a scene file's movers, if it declares any (task `moving`: `"random"`) |
    | `n_movers` | `3` | how many `movers="random"` draws |
    | `observe_movers` | `0` | add the `movers` part: the K nearest movers' presence, offset and velocity in the robot frame and size (6 per mover, zeros where fewer) |
    | `lidar_rate` | `False` | add the `lidar_rate` part: each ray's range change over the last step / lidar range |
    | `mover_baseline` | `True` | with movers, compute the baseline planner's time at each success (`info["baseline_time"]`; off saves its cost in training) |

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
    | then 6 K | movers | with ``observe_movers=K``: the K nearest movers, nearest first, each presence, offset (forward, left) / ``lidar_range``, velocity (forward, left) / 5, size / ``lidar_range`` (zeros pad) |
    | then n_rays | lidar_rate | with ``lidar_rate``: each ray's range change over the last step / ``lidar_range`` |

    Among movers the lidar sees them too, where they are at the step's end.

    ## Rewards

    Minimum time: ``-elapsed`` each step (to the exact moment the goal is reached in the last one), plus
    ``shaping * (d(s) - d(s')) / 5`` with ``d`` the planner's shortest distance-to-go (potential-based, Ng et
    al. 1999, with d = 0 at the goal), and ``-penalty`` when a collision, rollover or leaving the square
    ends the episode. The default penalty exceeds the time limit, so every success returns more than every
    failure. With ``near_penalty`` > 0 (off by default), a step whose swept clearance c comes within
    ``near_margin`` of the limit L (10 + ``safety_margin``) also costs ``near_penalty * elapsed * (1 - (c -
    L) / near_margin)``: a dense signal to keep a berth, which sparse collisions do not give (and which that
    ordering leaves out). Each step's term ``name`` is ``info["reward_<name>"]``.

    ## Starting State

    The task's start (O) with zero speed, heading as ``start_heading`` says.
    ``reset(options={"start": (x, y), "heading": rad, "goal": (x, y)})`` overrides them; on a random task
    ``reset(options={"scene": scene})`` (a ``Scene`` or a scene file) plays that episode on another scene. Under a scene
    distribution a reset first draws the scene: seed k of the distribution, k drawn by the env's generator from
    the training range [0, 1,000,000), or given as ``reset(options={"scene_seed": k})`` (held-out seeds are
    1,000,000 and above: ``agents/suites/scenes-200.json``); ``env.unwrapped.scene`` is the episode's scene.

    ## Episode End

    Terminated on reaching the goal (the last waypoint, in order, for the tour), on a collision (the swept
    motion comes closer than 10, plus ``safety_margin``, to an obstacle, or at any instant of the period to a
    mover, standing still included, certified to 1e-6), a rollover or leaving the square; with
    ``terminate_on_violation=False`` violations only add to ``info["cost"]`` (as in Safety-Gymnasium).
    Truncated after ``time_limit_factor * d0 / 5`` plus a U-turn's time, d0 being the shortest heading-free
    distance from the start. Stepping an ended episode raises ``RuntimeError``: call ``reset()``.

    ## Info

    The same keys, with the same types, at every step and at reset (``sweeper_env.env.core.info_keys()``), so
    that batching libraries (Gymnasium's vector envs, Tianshou, TorchRL) can stack them:

    | key | meaning |
    |---|---|
    | `elapsed_time`, `distance`, `clearance` | seconds and units so far; distance to the nearest obstacle now |
    | `speed`, `speed_limit`, `speed_limited`, `cost` | this step's speed, its rollover limit, whether the limiter clamped it, rules broken (0-3) |
    | `stage`, `is_success` | targets reached so far; whether the episode ended at the goal |
    | `reward_time`, `reward_shaping`, `reward_near`, `reward_penalty` | this step's reward terms, flat as MuJoCo's `reward_ctrl` (zeros at reset; an appended term adds its own) |
    | `start`, `start_heading`, `goal`, `start_distance` | the episode's start, heading, goal and shortest heading-free distance |
    | `scene_seed` | the seed of the episode's scene under a scene distribution (`-1` on a fixed scene) |
    | `cause` | a `sweeper_env.env.Cause`, an int: `NONE` (0) while the episode goes on, then `GOAL`, `COLLISION`, `ROLLOVER`, `OUT_OF_BOUNDS` or `TIME_LIMIT` (`str(cause)`: `"goal"`, ...) |
    | `path_length`, `path_time`, `min_clearance`, `total_cost` | the episode's figures so far (its summary at the end) |
    | `optimal_length`, `optimal_time`, `length_ratio`, `time_ratio` | against the exact optimum for the episode's start, heading and goal: at a success; `-1.0` before and for a failure |

    The goal layout adds `penalty`. Nothing is NaN, but for one key among movers: an env with movers adds
    `static_optimal_time` and `time_ratio_static` (the exact fastest time ignoring the movers, a lower bound, at
    a success), `baseline_time` (the baseline planner's time at every episode end, NaN where no route admits a
    speed profile; `sweeper_env.planner.moving`) and `time_ratio_baseline` (at a success).

    ## Version History

    * v0: initial release. Since sweeper-env 0.2: every info key at every step (`-1.0` where a figure does not
      exist yet, where it was NaN or absent), and the registered ids set no step cap (every episode ends at
      its own time limit, whatever the control period). Since 0.3: scene distributions (`scene="random"`), and the
      `scene_seed` info key. Since 0.4: moving obstacles (`movers`, task `moving`), their info keys and parts.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 20}

    def __init__(
        self,
        task: str = "O-A",
        scene: Scene | SceneDistribution | str | FilePath | None = None,
        scene_params: dict | None = None,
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
        movers: str | list | None = None,
        n_movers: int = 3,
        observe_movers: int = 0,
        lidar_rate: bool = False,
        mover_baseline: bool = True,
    ):
        # every option is validated once, into the config the core and the vector env share
        self.config = cfg = EnvConfig(
            task=task, scene=scene, scene_params=scene_params, obs_mode=obs_mode, render_mode=render_mode, control_period=control_period,
            n_rays=n_rays, lidar_range=lidar_range, lidar_fov_deg=lidar_fov_deg, goal_tolerance=goal_tolerance,
            time_limit_factor=time_limit_factor, terminate_on_violation=terminate_on_violation,
            speed_limiter=speed_limiter, start_heading=start_heading, shaping=shaping, penalty=penalty,
            near_penalty=near_penalty, near_margin=near_margin, safety_margin=safety_margin,
            field_spacing=field_spacing, optimal_time=optimal_time, max_episode_steps=max_episode_steps,
            route_hint=route_hint, movers=movers, n_movers=n_movers, observe_movers=observe_movers,
            lidar_rate=lidar_rate, mover_baseline=mover_baseline)
        self.render_mode = render_mode
        self.core = SweeperCore(cfg, 1)
        self.task, self.scene, self.world = cfg.task_spec, cfg.scene, self.core.world
        self.planner = self.core.sampler.planner
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.observation = observation_of(cfg)
        self.observation_space = self.observation.space
        if cfg.obs_mode == "goal":
            self.compute_reward = self.goal_reward
        self._episode: Episode | None = None
        self._done = False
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
        """The robot's state now, as a value (changing it changes nothing)."""
        if self._episode is None:
            raise RuntimeError("no episode yet: call reset()")
        st = self.core.robot_state(0)
        st.done = self._done
        return st

    @property
    def pose(self) -> tuple[float, float, float]:
        """(x, y, heading in radians) of the robot now."""
        self.episode  # noqa: B018  (raises before the first reset)
        c = self.core
        return float(c.x[0]), float(c.y[0]), float(c.heading[0])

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
        return ray_offsets(self.config.n_rays, self.config.lidar_fov), self.config.lidar_range

    def goal_pair(self) -> tuple[np.ndarray, np.ndarray]:
        """(achieved goal, desired goal) of the goal layout: the position and the next target, scaled."""
        achieved, desired = self.core.goal_pair()
        return achieved[0], desired[0]

    def goal_reward(self, achieved_goal, desired_goal, info) -> np.ndarray:
        """The goal layout's reward, for any batch of (achieved, desired) pairs (HER relabels with it;
        ``compute_reward`` is this method in the goal layout, and absent otherwise, as GoalEnv checkers expect):
        0 where the achieved point is within ``goal_tolerance`` of the desired one, else -control_period
        (time spent), minus the penalty where ``info`` says the step broke a rule (``cost`` > 0) and
        violations end episodes. ``info`` is a dict, or a sequence of dicts, one per pair."""
        achieved = np.asarray(achieved_goal, float)
        infos = [info] if isinstance(info, dict) else list(info) if info is not None else []
        shape = achieved.shape[:-1]
        cost = penalty = None
        if infos and len(infos) != int(np.prod(shape)):
            raise ValueError(f"compute_reward: {int(np.prod(shape))} goal pairs but {len(infos)} infos; give one info "
                             f"per pair (or a dict for a single pair)")
        if infos:
            cost = np.array([i.get("cost", 0.0) if isinstance(i, dict) else 0.0 for i in infos]).reshape(shape)
            penalty = np.array([i.get("penalty", 0.0) if isinstance(i, dict) else 0.0 for i in infos]).reshape(shape)
        return self.core.goal_reward(achieved, desired_goal, cost, penalty)

    def lidar_ranges(self) -> np.ndarray:
        """Ranges (n_rays,) to the first obstacle or wall along each ray from the robot's pose."""
        return self.core.lidar_ranges()[0]

    # -- episode --------------------------------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        drawn = self.draw_episode(seed, options)  # first: under a scene distribution it may bring a new core
        ep = self.core.start([0], [drawn])[0]
        self._episode, self._done = ep, False
        x, y = float(ep.start[0]), float(ep.start[1])
        self._trail = [(x, y)]
        info = self.core.info_row(None, 0)
        if self.render_mode == "human":
            self.render()
        return self.observation.row(self.observation.observe(self.core)), info

    def draw_episode(self, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple:
        """Seed (if given) and draw the next episode's points and start heading: (points, heading, source),
        what reset does first."""
        super().reset(seed=seed)
        self._use_scene(*choose_scene(self.config, self.np_random, options))
        return self.core.sampler.draw(self.np_random, options)

    def _use_scene(self, scene_seed: int, scene: Scene) -> None:
        """Make the core, world and planner those of the episode's scene (a drawn one, one given as a reset
        option, or the config's own); kept when it is the scene they are on."""
        if scene is not self.core.scene and (scene_seed != self.core.scene_seed[0] or scene != self.core.scene):
            self.core = SweeperCore(self.config.for_scene(scene), 1)
            self.core.scene_seed[0] = scene_seed
            self.scene, self.world, self.planner = scene, self.core.world, self.core.sampler.planner
            if self._renderer is not None:
                self._renderer.show(scene)

    # -- step: the core's, for one robot ---------------------------------------------------------------

    def step(self, action):
        if self._episode is None:
            raise RuntimeError("no episode yet: call reset()")
        if self._done:
            raise RuntimeError("step() after the episode ended (terminated or truncated): call reset() first")
        s = self.core.step(_checked(action))
        terminated, truncated = bool(s.terminated[0]), bool(s.truncated[0])
        self._done = terminated or truncated
        c = self.core
        self._trail.append((float(c.x[0]), float(c.y[0])))
        info = c.info_row(s, 0)
        cause = Cause(int(s.cause[0]))
        if cause:
            info.update(c.summary(0, cause))
        if self.render_mode == "human":
            self.render()
        obs = self.observation.row(self.observation.observe(c))
        if self.observation.layout == "goal":  # the sparse reward HER recomputes: (achieved next, desired now)
            centre, half = c.rows.goal_scale
            desired = (s.aimed[0] - centre) / half
            return obs, float(self.goal_reward(obs["achieved_goal"], desired, info)), terminated, truncated, info
        return obs, float(s.reward[0]), terminated, truncated, info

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


#: The options and derived constants an env shows as read-only attributes (``env.unwrapped.dt``, ...), by the
#: names agents read them under, each the config's value.
CONFIG_VIEWS = {"dt": "dt", "v0": "v0", "k_max": "k_max", "n_rays": "n_rays", "lidar_range": "lidar_range",
                "lidar_fov": "lidar_fov", "goal_tolerance": "goal_tolerance", "time_limit_factor": "time_limit_factor",
                "terminate_on_violation": "terminate_on_violation", "speed_limiter": "speed_limiter",
                "start_heading": "start_heading", "shaping": "shaping", "penalty": "penalty",
                "near_penalty": "near_penalty", "near_margin": "near_margin", "safety_margin": "safety_margin",
                "field_spacing": "field_spacing", "route_hint": "route_hint", "diagonal": "diagonal",
                "clearance_limit": "clearance_limit", "max_episode_steps": "step_cap"}
for _name, _field in CONFIG_VIEWS.items():
    setattr(SweeperEnv, _name, property(lambda self, f=_field: getattr(self.config, f), doc=f"The config's ``{_field}``."))


def observation_of(config: EnvConfig) -> Observation:
    """The observation of a configuration: the default parts, and the route hint where asked for."""
    parts = default_parts(config.n_rays) + ([route_part()] if config.route_hint else [])
    if config.observe_movers:
        parts.append(movers_part(config.observe_movers))
    if config.lidar_rate:
        parts.append(lidar_rate_part(config.n_rays))
    parts += list(EXTRA_PARTS)
    return Observation(parts, config.obs_mode)


def _checked(action) -> np.ndarray:
    """The action as a (1, 2) float array; refuses anything but 2 finite reals (wrong size, NaN, complex,
    text, bools). Clipping and straightening are the core's."""
    a = np.asarray(action)
    if a.dtype.kind not in "fiu" or a.size != 2:
        raise ValueError(f"action must be 2 real numbers (speed, curvature), got {action!r}")
    a = a.astype(np.float64).reshape(1, 2)
    if not np.isfinite(a).all():
        raise ValueError(f"action must be finite, got {action!r}")
    return a
