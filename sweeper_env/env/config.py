"""The env's options as one validated, frozen value: built once from the keyword arguments, shared by the
single env, the vector env, the episode sampler and the core.

:class:`EnvConfig` holds every option of :class:`sweeper_env.env.SweeperEnv` (the same names and defaults)
and the constants derived from them and the scene (speed limit, turn curvature, the time limit's U-turn
allowance, the collision limit). A bad value is refused here, by name, before anything is built.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path as FilePath

import numpy as np

from sweeper_env.robot import speed_limit
from sweeper_env.scene import (SCENE_DISTRIBUTIONS, Scene, SceneDistribution, SceneError, default_scene, load_scene,
                               scene_distribution)
from sweeper_env.scene.movers import check_movers
from sweeper_env.tasks import Task, get_task

#: Starts and goals of the random task are at least this far apart.
MIN_RANDOM_SEPARATION = 50.0
RENDER_MODES = ("human", "rgb_array")
#: The shaping potential's grid has at most this many points (8-unit spacing on the CUMCM scene: 10,201).
MAX_FIELD_POINTS = 4_000_000
OBS_MODES = ("flat", "dict", "goal")


@dataclass(frozen=True)
class EnvConfig:
    """Every option of the env, validated (the names, defaults and meanings of ``SweeperEnv``'s table)."""

    task: str = "O-A"
    scene: Scene | SceneDistribution | str | FilePath | None = None
    scene_params: dict | None = None
    obs_mode: str = "flat"
    render_mode: str | None = None
    control_period: float = 0.5
    n_rays: int = 32
    lidar_range: float = 200.0
    lidar_fov_deg: float = 360.0
    goal_tolerance: float = 2.0
    time_limit_factor: float = 3.0
    terminate_on_violation: bool = True
    speed_limiter: bool = False
    start_heading: float | str | tuple | None = None
    shaping: float = 1.0
    penalty: float | None = None
    near_penalty: float = 0.0
    near_margin: float = 1.0
    safety_margin: float = 0.0
    field_spacing: float = 8.0
    optimal_time: str = "fastest"
    max_episode_steps: int | None = None
    route_hint: bool = False
    movers: str | tuple | list | None = None
    n_movers: int = 3
    observe_movers: int = 0
    lidar_rate: bool = False
    mover_baseline: bool = True
    #: derived in __post_init__ (not options)
    task_spec: Task = field(init=False, repr=False, compare=False)
    #: the scene distribution a reset draws from (None: the one scene of ``scene``, always); ``scene`` is then
    #: the distribution's template (its bounds, clearance and robot, no obstacles) until a core takes a drawn one
    scenes: SceneDistribution | None = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        set_ = object.__setattr__  # a frozen dataclass normalises its own fields once, here
        set_(self, "task_spec", get_task(self.task))
        if self.render_mode is not None and self.render_mode not in RENDER_MODES:
            raise ValueError(f"unknown render_mode {self.render_mode!r}; use one of {list(RENDER_MODES)}")
        if self.obs_mode not in OBS_MODES:
            raise ValueError(f"unknown obs_mode {self.obs_mode!r}; use one of {list(OBS_MODES)}")
        for name in ("control_period", "lidar_range", "goal_tolerance", "field_spacing"):
            require_number(name, getattr(self, name), positive=True)
        require_number("time_limit_factor", self.time_limit_factor, minimum=1.0)
        require_number("shaping", self.shaping)
        require_number("near_penalty", self.near_penalty, minimum=0.0)
        require_number("near_margin", self.near_margin, positive=True)
        require_number("safety_margin", self.safety_margin, minimum=0.0)
        require_number("lidar_fov_deg", self.lidar_fov_deg, positive=True)
        if self.lidar_fov_deg > 360:
            raise ValueError(f"lidar_fov_deg must be in (0, 360], got {self.lidar_fov_deg!r}")
        if self.goal_tolerance >= MIN_RANDOM_SEPARATION:
            raise ValueError(f"goal_tolerance must be below {MIN_RANDOM_SEPARATION:g}, got {self.goal_tolerance!r}")
        n = self.n_rays
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
            raise ValueError(f"n_rays must be a non-negative integer, got {n!r}")
        for name in ("terminate_on_violation", "speed_limiter", "route_hint", "lidar_rate", "mover_baseline"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise ValueError(f"{name} must be True or False, got {getattr(self, name)!r}")
        heading = self.start_heading
        if isinstance(heading, (tuple, list)):
            heading = heading_interval(heading)
        elif not (heading is None or heading == "random"):
            require_number("start_heading", heading, what="None, 'random', (lo, hi) or a heading in radians")
        if heading is None and self.task_spec.random:
            heading = "random"
        set_(self, "start_heading", heading)
        if self.penalty is not None:
            require_number("penalty", self.penalty, minimum=0.0)
        if self.optimal_time not in ("fastest", "shortest"):
            raise ValueError(f"optimal_time must be 'fastest' or 'shortest', got {self.optimal_time!r}")
        m = self.max_episode_steps
        if m is not None and (isinstance(m, bool) or not isinstance(m, (int, np.integer)) or m < 1):
            raise ValueError(f"max_episode_steps must be None or a positive integer, got {m!r}")
        scene = self.scene if self.scene is not None else self.task_spec.scene
        scenes = None
        if isinstance(scene, SceneDistribution) or (isinstance(scene, str) and scene in SCENE_DISTRIBUTIONS):
            scenes = scene_distribution(scene)
            if self.scene_params is not None:
                scenes = scene_distribution({**{f.name: getattr(scenes, f.name) for f in dataclasses.fields(scenes)},
                                             **dict(self.scene_params)})
            scene = scenes.template()
        elif self.scene_params is not None:
            raise ValueError(f"scene_params are the parameters of a scene distribution; give scene='random' (or one of "
                             f"{list(SCENE_DISTRIBUTIONS)}) with them, not scene={self.scene!r}")
        else:
            scene = load_scene(scene) if isinstance(scene, (str, FilePath)) else (scene or default_scene())
        if not isinstance(scene, Scene):
            raise ValueError(f"scene must be a Scene, a scene file path, a scene distribution ({list(SCENE_DISTRIBUTIONS)} "
                             f"or a SceneDistribution) or None, got {type(self.scene).__name__}")
        set_(self, "scene", scene)
        set_(self, "scenes", scenes)
        if scenes is not None and not self.task_spec.random:
            raise ValueError(f"task {self.task!r} visits named points, which a drawn scene does not have; a scene "
                             f"distribution takes a random task (task='random')")
        x0, y0, x1, y1 = scene.bounds
        points = (math.ceil((x1 - x0) / self.field_spacing) + 1) * (math.ceil((y1 - y0) / self.field_spacing) + 1)
        if points > MAX_FIELD_POINTS:  # the shaping grid's tables take tens of bytes per point and circle
            finest = math.sqrt((x1 - x0) * (y1 - y0) / MAX_FIELD_POINTS)
            raise ValueError(f"field_spacing {self.field_spacing!r} makes a shaping grid of {points:.3g} points on this "
                             f"scene (at most {MAX_FIELD_POINTS:,}); use a spacing of at least {finest:.2f}")
        for name in ("control_period", "lidar_range", "lidar_fov_deg", "goal_tolerance", "time_limit_factor",
                     "shaping", "near_penalty", "near_margin", "safety_margin", "field_spacing"):
            set_(self, name, float(getattr(self, name)))
        for name in ("terminate_on_violation", "speed_limiter", "route_hint", "lidar_rate", "mover_baseline"):
            set_(self, name, bool(getattr(self, name)))
        self._check_movers(scene)
        set_(self, "n_rays", int(self.n_rays))
        if self.penalty is not None:
            set_(self, "penalty", float(self.penalty))
        if m is not None:
            set_(self, "max_episode_steps", int(m))

    def _check_movers(self, scene: Scene) -> None:
        """``movers``: None (the scene file's movers, if it declares any; else the task's), "random" (``n_movers``
        drawn at every reset) or a list of specs, checked here (errors name the mover)."""
        set_ = object.__setattr__
        for name in ("n_movers", "observe_movers"):
            n = getattr(self, name)
            if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
                raise ValueError(f"{name} must be a non-negative integer, got {n!r}")
            set_(self, name, int(n))
        movers = self.movers
        if movers is None:
            movers = scene.movers if scene.movers else self.task_spec.movers
        if movers is None:
            if self.observe_movers or self.lidar_rate:
                raise ValueError("observe_movers and lidar_rate observe moving obstacles; give movers='random' (or a list "
                                 "of mover specs), or use sweeper_env/SweeperMoving-v0")
            return
        if isinstance(movers, str):
            if movers != "random":
                raise ValueError(f"movers must be None, 'random' or a list of mover specs, got {movers!r}")
        else:
            try:
                movers = check_movers(movers, scene.bounds)
            except SceneError as exc:
                raise ValueError(f"movers: {exc}") from None
            if self.scenes is not None:
                raise ValueError("movers given as specs have fixed trajectories, which a drawn scene's obstacles may cross; "
                                 "use movers='random' with a scene distribution")
        set_(self, "movers", movers)

    @property
    def has_movers(self) -> bool:
        """Whether episodes have moving obstacles (the mover info keys and rules are on)."""
        return self.movers is not None

    @classmethod
    def from_kwargs(cls, **kwargs) -> "EnvConfig":
        """The config of these keyword arguments; an unknown one is a TypeError that lists the known."""
        unknown = sorted(set(kwargs) - set(option_names()))
        if unknown:
            raise TypeError(f"unknown env option(s) {unknown}; the options are {option_names()}")
        return cls(**kwargs)

    def for_scene(self, scene: Scene) -> "EnvConfig":
        """This config with a drawn ``scene`` of its distribution in place of the template (nothing else changes:
        a distribution's scenes share the template's bounds, clearance and robot, so every derived constant holds)."""
        cfg = copy.copy(self)
        object.__setattr__(cfg, "scene", scene)
        return cfg

    def replace(self, **changes) -> "EnvConfig":
        """A copy with ``changes`` (validated again)."""
        kwargs = {name: getattr(self, name) for name in option_names()}
        if self.scenes is not None:  # the distribution, its parameters already in it (not the template scene)
            kwargs.update(scene=self.scenes, scene_params=None)
        return EnvConfig.from_kwargs(**{**kwargs, **changes})

    # -- derived constants ------------------------------------------------------------------------------

    @property
    def dt(self) -> float:
        return self.control_period

    @property
    def v0(self) -> float:
        return float(self.scene.max_speed)

    @property
    def k_max(self) -> float:
        """The tightest legal curvature, 1 / min_turn_radius."""
        return 1.0 / self.scene.min_turn_radius

    @property
    def lidar_fov(self) -> float:
        return math.radians(self.lidar_fov_deg)

    @property
    def u_turn(self) -> float:
        """A U-turn at the tightest legal radius and speed: the time limit's allowance for a start heading."""
        r = float(self.scene.min_turn_radius)
        return math.pi * r / speed_limit(r, self.v0)

    @property
    def diagonal(self) -> float:
        x0, y0, x1, y1 = self.scene.bounds
        return math.hypot(x1 - x0, y1 - y0)

    @property
    def clearance_limit(self) -> float:
        """What the episode counts as a collision: a motion closer than this to an obstacle."""
        return self.scene.clearance + self.safety_margin

    @property
    def step_cap(self) -> float:
        """``max_episode_steps`` as a number (inf when None)."""
        return math.inf if self.max_episode_steps is None else self.max_episode_steps


def option_names() -> list[str]:
    """The env's options, in the table's order."""
    return [f.name for f in dataclasses.fields(EnvConfig) if f.init]


def require_number(name: str, value, positive: bool = False, minimum: float | None = None, what: str | None = None):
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


def heading_interval(value) -> tuple[float, float]:
    """A ``start_heading`` interval (lo, hi) of radians as floats, lo < hi <= lo + 2 pi; refused otherwise."""
    if len(value) != 2:
        raise ValueError(f"start_heading as an interval is (lo, hi) in radians, got {value!r}")
    for x in value:
        require_number("start_heading", x, what="(lo, hi) of finite radians")
    lo, hi = float(value[0]), float(value[1])
    if not lo < hi <= lo + 2 * math.pi:
        raise ValueError(f"start_heading (lo, hi) needs lo < hi <= lo + 2 pi, got {value!r}")
    return lo, hi
