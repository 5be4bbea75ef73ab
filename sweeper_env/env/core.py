"""SweeperCore: the state of N robots as arrays, and every rule of the env applied once, to all of them.

The single env (:class:`~sweeper_env.env.sweeper.SweeperEnv`) is this core at N = 1; the vector env
(:class:`~sweeper_env.env.vector.SweeperVectorEnv`) is this core with autoreset. One step is:

1. **drive** (:mod:`sweeper_env.env.rules`): decode each action and apply the rollover limit (or the
   limiter), drive the period exactly (a segment or an arc), stopping where the next target is reached;
   the swept clearance, the bounds, the new pose and its clearance, the stage;
2. **potential**: the shaping potential at each new position, gathered from the goals' grids;
3. **reward and end**: the named reward terms of :data:`REWARD_TERMS` and their sum, termination with a
   cause code, truncation.

The drive and the potential's gather run as compiled loops (:mod:`sweeper_env.kernels`, numba) when numba is
installed, else as numpy array functions, which are the reference the tests hold the loops to.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from sweeper_env import kernels
from sweeper_env.env import moving, rules
from sweeper_env.kernels import step as ks
from sweeper_env.env.config import EnvConfig
from sweeper_env.env.episode import NO_VALUE, Cause, Episode, RobotState, episode_summary
from sweeper_env.env.potentials import PotentialRows
from sweeper_env.env.sampler import Drawn, EpisodeSampler
from sweeper_env.world import World

#: Why an episode ended, by code (NONE, 0: it goes on).
GOES_ON, GOAL, COLLISION, ROLLOVER, OUT_OF_BOUNDS, TIME_LIMIT = tuple(Cause)
#: Every info's keys but the reward terms', in order, at every step and reset (:func:`info_keys` has them all;
#: the goal layout adds ``penalty``). Figures that do not exist yet are :data:`~sweeper_env.env.episode.NO_VALUE`,
#: and ``cause`` is ``Cause.NONE`` (0) while the episode goes on.
INFO_KEYS = ("elapsed_time", "distance", "clearance", "speed", "speed_limit", "speed_limited", "cost", "stage",
             "is_success", "start", "start_heading", "goal", "start_distance", "scene_seed", "cause", "path_length",
             "path_time", "min_clearance", "total_cost", "optimal_length", "optimal_time", "length_ratio", "time_ratio")
#: The info keys an env with movers adds (after the others): the static optimum (the exact fastest time
#: ignoring the movers, a lower bound) and the baseline planner's time among them, with the episode's time
#: against each; NO_VALUE until a success, ``baseline_time`` NaN where no route admits a speed profile.
MOVER_INFO_KEYS = ("static_optimal_time", "time_ratio_static", "baseline_time", "time_ratio_baseline")
#: The core's names for rows of its packed state.
_ROW_NAMES = ("x", "y", "heading", "speed", "curvature", "time", "distance", "cost", "here", "min_clearance", "potential",
              "time_limit", "penalty", "stage", "steps")
#: Comparisons of times and limits allow this much float noise (a drive at exactly a limit is legal).
TOL = rules.TOL


@dataclass(frozen=True)
class RewardTerm:
    """One named term of the step reward: ``weight(config) * value(step, core)``, an array over robots."""

    name: str
    weight: Callable[[EnvConfig], float]
    value: Callable[["Step", "SweeperCore"], np.ndarray]


#: The step reward's terms, in the order they are summed; each step's term ``name`` is ``info["reward_<name>"]``
#: (flat keys, as Gymnasium's MuJoCo envs give ``reward_ctrl``: batching clients take no nested infos).
#: Appending one adds it to every env made from then on, single and vector alike.
REWARD_TERMS: list[RewardTerm] = [
    RewardTerm("time", lambda cfg: 1.0, lambda s, core: -s.elapsed),
    RewardTerm("shaping", lambda cfg: cfg.shaping, lambda s, core: (s.potential_before - s.potential_after) / core.v0),
    RewardTerm("near", lambda cfg: cfg.near_penalty, lambda s, core: -s.elapsed * s.near_depth),
    RewardTerm("penalty", lambda cfg: 1.0, lambda s, core: np.where(s.failed, -core.penalty, 0.0)),
]


def info_keys() -> tuple[str, ...]:
    """Every info's keys, in order: :data:`INFO_KEYS` with ``reward_<name>`` of each of :data:`REWARD_TERMS`
    after ``is_success`` (the goal layout adds ``penalty``)."""
    at = INFO_KEYS.index("is_success") + 1
    return INFO_KEYS[:at] + tuple(f"reward_{t.name}" for t in REWARD_TERMS) + INFO_KEYS[at:]


@dataclass
class Step:
    """What one step did, per robot (arrays of N): the command, the motion, the terms and the ending."""

    live: np.ndarray
    speed: np.ndarray
    curvature: np.ndarray
    limit: np.ndarray
    limited: np.ndarray
    rollover: np.ndarray
    moved: np.ndarray
    elapsed: np.ndarray
    clearance: np.ndarray  # of the swept motion (inf beyond the measured band)
    reached: np.ndarray
    collision: np.ndarray
    out_of_bounds: np.ndarray
    cost: np.ndarray
    goal: np.ndarray
    aimed: np.ndarray  # (N, 2): the target each step drove at (before a stage advance)
    potential_before: np.ndarray = None
    potential_after: np.ndarray = None
    near_depth: np.ndarray = None
    failed: np.ndarray = None
    terminated: np.ndarray = None
    truncated: np.ndarray = None
    cause: np.ndarray = None  # int codes of Cause
    terms: dict = None
    reward: np.ndarray = None
    out_f: np.ndarray = None  # the compiled drive's packed outputs (rows of sweeper_env.kernels.step)
    out_b: np.ndarray = None


class SweeperCore:
    """N robots of one configuration in one world: their arrays, their episodes and the step's rules."""

    def __init__(self, config: EnvConfig, n: int, world: World | None = None):
        self.config = config
        self.n = int(n)
        self.scene = config.scene
        self.world = world if world is not None else new_world(config)
        self.sampler = EpisodeSampler(config, self.world)
        self.v0, self.k_max, self.dt = config.v0, config.k_max, config.dt
        self.diagonal, self.lidar_range = config.diagonal, config.lidar_range
        n, t = self.n, self.sampler.n_targets
        # the state, packed (one row per quantity) for the compiled loops; the names are views of the rows,
        # so every update is in place
        self.state_f = np.zeros((ks.N_FLOAT, n))
        self.state_i = np.zeros((ks.N_INT, n), np.int64)
        self._name_rows()
        self.targets = np.zeros((n, t, 2))
        self.n_targets = np.full(n, t, np.int64)
        self._last_target = self.n_targets - 1
        # each episode's start, start heading, goal and start distance, for the infos
        self.start_xy, self.goal_xy = np.zeros((n, 2)), np.zeros((n, 2))
        self.start_heading, self.start_distance = np.zeros(n), np.zeros(n)
        #: the seed of each robot's scene, drawn from a scene distribution (-1: the config's one scene)
        self.scene_seed = np.full(n, -1, np.int64)
        self.aimed = np.zeros((n, 2))
        self.episodes: list[Episode | None] = [None] * n
        self.rows = PotentialRows(self.sampler.departures, n, t, route=config.route_hint)
        self.params = rules.params(config, self.world)
        #: whether the drive runs as the compiled loop (numba installed) or as numpy (the reference)
        self.compiled = kernels.AVAILABLE
        self._everyone = np.ones(self.n, np.bool_)
        self._index = np.arange(self.n)
        self._corners: np.ndarray | None = None  # the route corners at the robots' positions, once computed
        #: each robot's movers (sweeper_env.env.moving.MoverState; None where the config has none)
        self.mover_states: list = [None] * self.n
        #: each robot's lidar ranges before its last step (the ``lidar_rate`` part's reference)
        self.ranges_before: np.ndarray | None = None
        self._info_layout = info_layout(config)

    def _name_rows(self) -> None:
        f, i = self.state_f, self.state_i
        self.x, self.y, self.heading, self.speed, self.curvature = f[ks.X], f[ks.Y], f[ks.HEADING], f[ks.SPEED], f[ks.CURVATURE]
        self.time, self.distance, self.cost, self.here = f[ks.TIME], f[ks.DISTANCE], f[ks.COST], f[ks.HERE]
        self.min_clearance, self.potential = f[ks.MIN_CLEARANCE], f[ks.POTENTIAL]
        self.time_limit, self.penalty = f[ks.TIME_LIMIT], f[ks.PENALTY]
        self.stage, self.steps = i[ks.STAGE], i[ks.STEPS]

    def __getstate__(self):
        state = self.__dict__.copy()
        for name in _ROW_NAMES:  # views of state_f / state_i: a pickle would make them copies
            state.pop(name, None)
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._name_rows()

    # -- episodes --------------------------------------------------------------------------------------

    def start(self, robots, drawn: list[Drawn]) -> list[Episode]:
        """Start episodes ``drawn`` (from :meth:`EpisodeSampler.draw`) on ``robots``: their potentials are
        built together (one batched clearance check for all new goals) and the robots placed."""
        robots = [int(i) for i in robots]
        self._corners = None
        for i in robots:
            self.rows.release(i)
        potentials = self.rows.build(self.sampler, robots, drawn)
        episodes = [self.sampler.finish(d, p) for d, p in zip(drawn, potentials)]
        fastest = self.config.optimal_time == "fastest"
        for ep in episodes:  # the yardsticks, computed beside the episode (sweeper_env.env.yardstick)
            ep.prefetch(fastest)
        self._place(robots, episodes)
        return episodes

    def _place(self, robots: list[int], episodes: list[Episode]) -> None:
        """Put ``robots`` at their episodes' starts, standing, with nothing done yet (one assignment a field)."""
        at = np.asarray(robots, int)
        starts = np.array([ep.start for ep in episodes], float).reshape(-1, 2)
        here = self.world.clearances(starts)
        for i, ep in zip(robots, episodes):
            self.episodes[i] = ep
            self.rows.hold(i, ep.distance_to_go)
        self.x[at], self.y[at] = starts[:, 0], starts[:, 1]
        self.heading[at] = self.start_heading[at] = [ep.heading for ep in episodes]
        for row in (self.speed, self.curvature, self.time, self.distance, self.cost, self.stage, self.steps):
            row[at] = 0
        self.targets[at] = [ep.targets for ep in episodes]
        self.time_limit[at], self.penalty[at] = [ep.time_limit for ep in episodes], [ep.penalty for ep in episodes]
        self.start_xy[at], self.goal_xy[at] = starts, [ep.goal for ep in episodes]
        self.start_distance[at] = self.potential[at] = [ep.start_distance for ep in episodes]
        if self.config.has_movers:
            for k, (i, ep) in enumerate(zip(robots, episodes)):
                self.mover_states[i] = state = moving.MoverState(ep.movers)
                here[k] = min(here[k], state.clearance(float(ep.start[0]), float(ep.start[1])))
                if self.ranges_before is not None:
                    self.ranges_before[i] = np.nan  # no step yet: the rate is 0 (see lidar_rates)
        self.here[at] = self.min_clearance[at] = here

    def robot_state(self, i: int) -> RobotState:
        """Robot ``i``'s state as a value (a snapshot: changing it changes nothing)."""
        return RobotState(float(self.x[i]), float(self.y[i]), float(self.heading[i]), float(self.speed[i]),
                          float(self.curvature[i]), int(self.stage[i]), float(self.time[i]), float(self.distance[i]),
                          float(self.cost[i]), int(self.steps[i]), float(self.here[i]), float(self.min_clearance[i]),
                          False)

    # -- infos: the same keys, with the same types, at every step and reset -------------------------------

    def infos(self, s: Step | None, robots=None) -> dict:
        """The info of every robot (or of ``robots``) as arrays, by :func:`info_keys`: the step's figures
        (``s``), or a reset's (``s`` None); an episode's end overwrites the summary keys (:meth:`summary`)."""
        (fkeys, floats), (bkeys, flags), (ikeys, ints), points, cause = self._info_parts(s, robots)
        out = dict.fromkeys(self._info_layout[0])
        out.update(zip(fkeys, floats))
        out.update(zip(bkeys, flags))
        out.update(zip(ikeys, ints))
        out.update(points)
        out["cause"] = cause
        return out

    def info_row(self, s: Step | None, i: int) -> dict:
        """Robot ``i``'s info (:meth:`infos`) as Python values (arrays for points), each kind of number
        converted in one ``tolist``: what the single env returns."""
        (fkeys, floats), (bkeys, flags), (ikeys, ints), points, cause = self._info_parts(s, slice(i, i + 1))
        out = dict.fromkeys(self._info_layout[0])
        out.update(zip(fkeys, floats[:, 0].tolist()))
        out.update(zip(bkeys, flags[:, 0].tolist()))
        out.update(zip(ikeys, ints[:, 0].tolist()))
        for key, value in points.items():
            out[key] = value[0]
        out["cause"] = cause[0]
        return out

    def _info_parts(self, s: Step | None, robots) -> tuple:
        """The info's figures of ``robots`` (None: all; indices, or a slice) by kind, one row per key: ((float
        keys, (K, n) floats), (flag keys, flags), (int keys, ints), {point key: (n, 2)}, causes (n,) as objects).
        The keys that read the state are one gather; a reset's step figures are one constant column."""
        rows = slice(None) if robots is None else robots if isinstance(robots, slice) else np.asarray(robots, int)
        n = len(self._index[rows])
        _, fkeys, state_rows, step_at, episode_at, none_at = self._info_layout
        floats = np.empty((len(fkeys), n))
        floats[:len(state_rows)] = self.state_f[state_rows][:, rows]
        if s is not None:
            floats[step_at] = s.speed[rows]
            floats[step_at + 1] = s.limit[rows]
            floats[step_at + 2] = s.cost[rows]
            for k, term in enumerate(REWARD_TERMS):
                floats[step_at + 3 + k] = s.terms[term.name][rows]
        else:  # a reset: standing still, at the straight-line limit, nothing earned yet
            floats[step_at:episode_at] = 0.0
            floats[step_at + 1] = self.v0
        floats[episode_at] = self.start_heading[rows]
        floats[episode_at + 1] = self.start_distance[rows]
        floats[none_at:] = NO_VALUE
        flags = np.zeros((2, n), np.bool_)
        if s is not None:
            flags[0] = s.limited[rows]
        ints = np.empty((2, n), np.int64)
        ints[0], ints[1] = self.stage[rows], self.scene_seed[rows]
        points = {"start": self.start_xy[rows].copy(), "goal": self.goal_xy[rows].copy()}
        return ((fkeys, floats), (("speed_limited", "is_success"), flags), (("stage", "scene_seed"), ints), points,
                np.array([Cause.NONE] * n, dtype=object))

    def summary(self, i: int, cause: Cause) -> dict:
        """The end-of-episode figures of robot ``i`` (judged against the optimum where it succeeded)."""
        out = episode_summary(self.robot_state(i), self.episodes[i], cause, self.config.optimal_time)
        if self.config.has_movers:
            out.update(mover_summary(out, self.episodes[i], self.config))
        return out

    # -- step ------------------------------------------------------------------------------------------

    def step(self, actions: np.ndarray, live: np.ndarray | None = None) -> Step:
        """Step every ``live`` robot (all by default) with ``actions`` (N, 2) of finite floats in any range;
        robots not live keep their state and get a zero reward."""
        live = self._everyone if live is None else np.ascontiguousarray(live, np.bool_)
        self.aimed = np.ascontiguousarray(self.next_target())
        if self.config.has_movers:
            before = (self.x.copy(), self.y.copy(), self.heading.copy(), self.time.copy())
            if self.config.lidar_rate:
                self.ranges_before = np.where(live[:, None], self.lidar_ranges(), self.ranges_before
                                              if self.ranges_before is not None else np.nan)
        s = rules.drive(self, np.ascontiguousarray(actions, np.float64), live)
        if self.config.has_movers:
            moving.check_period(self, s, before, live)
        gathered, self._corners = self.rows.gather(self.x, self.y, self.stage, self.next_target(), self.config.route_hint,
                                                   self.compiled)
        if self.compiled:
            f, b = np.empty((ks.N_FIN_F, self.n)), np.empty((ks.N_FIN_B, self.n), np.bool_)
            s.cause = np.empty(self.n, np.int64)
            ks.finish(live, s.out_f, s.out_b, gathered, self.state_f, self.state_i, self.params, f, b, s.cause)
            s.potential_before, s.potential_after, s.near_depth = f[ks.F_BEFORE], f[ks.F_AFTER], f[ks.F_DEPTH]
            s.failed, s.terminated, s.truncated = b[ks.FB_FAILED], b[ks.FB_TERMINATED], b[ks.FB_TRUNCATED]
        else:
            self.finish_numpy(s, gathered, live)
        everyone = live is self._everyone or bool(live.all())
        s.terms, s.reward = {}, None
        for term in REWARD_TERMS:
            weight, value = term.weight(self.config), term.value(s, self)
            if weight != 1.0:
                value = weight * value
            if not everyone:
                value = np.where(live, value, 0.0)
            s.terms[term.name] = value
            s.reward = value if s.reward is None else s.reward + value
        return s

    def finish_numpy(self, s: Step, gathered: np.ndarray, live: np.ndarray) -> None:
        """The step's end for every robot (the reference of :func:`sweeper_env.kernels.step.finish`): the
        potential before and after (0 at the goal; where no path leaves a point, the distance driven is added
        to the last), the near band's depth, failure, termination, truncation and the cause code."""
        s.potential_before = self.potential.copy()
        after = np.where(s.goal, 0.0, gathered)
        s.potential_after = np.where(np.isfinite(after), after, self.potential + s.moved)
        self.potential[live] = s.potential_after[live]
        cfg = self.config
        s.near_depth = (np.clip(1.0 - (s.clearance - cfg.clearance_limit) / cfg.near_margin, 0.0, 1.0)
                        if cfg.near_penalty != 0.0 else np.zeros(self.n))
        violation = s.collision | s.rollover | s.out_of_bounds
        s.failed = live & violation & cfg.terminate_on_violation
        s.terminated = s.failed | (s.goal & ~s.failed)
        s.truncated = live & ~s.terminated & ((self.time >= self.time_limit - TOL) | (self.steps >= cfg.step_cap))
        cause = np.where(s.collision, COLLISION, np.where(s.rollover, ROLLOVER, OUT_OF_BOUNDS))
        s.cause = np.where(s.failed, cause, np.where(s.goal, GOAL, np.where(s.truncated, TIME_LIMIT, GOES_ON)))

    def goal_reward(self, achieved: np.ndarray, desired: np.ndarray, cost, penalty) -> np.ndarray:
        """The goal layout's sparse reward for (achieved, desired) pairs in goal-space units: 0 within
        ``goal_tolerance``, else -control_period, minus the penalty where the step broke a rule (cost > 0)
        and violations end episodes."""
        centre, half = self.rows.goal_scale
        distance = np.linalg.norm(np.asarray(achieved, float) - np.asarray(desired, float), axis=-1) * half
        reward = np.where(distance <= self.config.goal_tolerance + 1e-9, 0.0, -self.dt)
        if self.config.terminate_on_violation and cost is not None:
            reward = reward - np.where(np.asarray(cost, float) > 0, np.asarray(penalty, float), 0.0)
        return reward

    # -- what the observation parts read ------------------------------------------------------------------

    def next_target(self) -> np.ndarray:
        """(N, 2): each robot's next target (its last once all are reached)."""
        return self.targets[self._index, np.minimum(self.stage, self._last_target)]

    def goal_pair(self) -> tuple[np.ndarray, np.ndarray]:
        """(achieved, desired) goals of the goal layout: positions and next targets in goal-space units."""
        centre, half = self.rows.goal_scale
        return (np.stack([self.x, self.y], axis=1) - centre) / half, (self.next_target() - centre) / half

    def lidar_ranges(self) -> np.ndarray:
        """(N, n_rays) ranges to the first obstacle or wall along each ray."""
        cfg = self.config
        ranges = self.world.lidars(self.x, self.y, self.heading, cfg.n_rays, cfg.lidar_range, cfg.lidar_fov,
                                   outside=self.here >= 0)
        return moving.patch_ranges(self, ranges) if cfg.has_movers else ranges

    def lidar_rates(self) -> np.ndarray:
        """(N, n_rays): each ray's range change over the last step, / lidar range (0 before the first step)."""
        now = self.lidar_ranges()
        if self.ranges_before is None:
            return np.zeros_like(now)
        return np.nan_to_num((now - self.ranges_before) / self.config.lidar_range, nan=0.0)

    def potentials(self) -> np.ndarray:
        """The shaping potential at every robot's position, for its current stage."""
        return self.rows.gather(self.x, self.y, self.stage, self.next_target(), False, self.compiled)[0]

    def route_corners(self) -> np.ndarray:
        """(N, 2): where each robot's shortest route to its next target first touches a clearance circle."""
        if self._corners is None:
            self._corners = self.rows.gather(self.x, self.y, self.stage, self.next_target(), True, self.compiled)[1]
        return self._corners


def info_layout(config: EnvConfig) -> tuple:
    """How a configuration's infos are laid out: (every key in order: :func:`info_keys`, then ``penalty`` in
    the goal layout, then the movers'; the float keys in their table's order; the state rows the first of
    them read; where the step's figures, the episode's and the not-yet figures start in that table)."""
    order = (info_keys() + (("penalty",) if config.obs_mode == "goal" else ())
             + (MOVER_INFO_KEYS if config.has_movers else ()))
    state = [("elapsed_time", ks.TIME), ("distance", ks.DISTANCE), ("clearance", ks.HERE), ("path_length", ks.DISTANCE),
             ("path_time", ks.TIME), ("min_clearance", ks.MIN_CLEARANCE), ("total_cost", ks.COST)]
    if config.obs_mode == "goal":  # what HER's compute_reward needs of a step's info
        state.append(("penalty", ks.PENALTY))
    step = ["speed", "speed_limit", "cost"] + [f"reward_{t.name}" for t in REWARD_TERMS]
    none = ["optimal_length", "optimal_time", "length_ratio", "time_ratio"] + list(MOVER_INFO_KEYS if config.has_movers else ())
    floats = [k for k, _ in state] + step + ["start_heading", "start_distance"] + none
    return (order, floats, [r for _, r in state], len(state), len(state) + len(step), len(state) + len(step) + 2)


def mover_summary(summary: dict, episode: Episode, config: EnvConfig) -> dict:
    """The mover keys of an episode's end: against the static optimum (at a success), and the baseline's time
    (at every end, so that "success where a baseline exists" can be counted; unless ``mover_baseline`` is off)
    with the episode's time against it (at a success)."""
    out = dict.fromkeys(MOVER_INFO_KEYS, NO_VALUE)
    if config.mover_baseline:
        out["baseline_time"] = base = episode.baseline(config)
        if summary["is_success"]:
            out["time_ratio_baseline"] = summary["path_time"] / base if np.isfinite(base) else float("nan")
    if summary["is_success"] and summary["optimal_time"] != NO_VALUE:
        out["static_optimal_time"], out["time_ratio_static"] = summary["optimal_time"], summary["time_ratio"]
    return out


def new_world(config: EnvConfig) -> World:
    """The scene's Pymunk world, measuring motions exactly as far as the near band and the margin reach."""
    return World(config.scene, near=config.safety_margin + config.near_margin)

