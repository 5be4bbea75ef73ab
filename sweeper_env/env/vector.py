"""SweeperVectorEnv: N robots stepped in one batched numpy pass, the same episodes as N SweeperEnvs.

``gym.make_vec("sweeper_env/Sweeper-v0", num_envs=N, vectorization_mode="vector_entry_point", **kwargs)``
builds it. Each sub-env is a :class:`SweeperEnv` used only to draw its episodes (its seed, RNG and options
are the single env's), so episode for episode the batched results equal the single env's; the step
itself (action decoding, motion, swept clearance, goal crossing, lidar, shaping, termination, autoreset)
runs over arrays. Geometry comes from the one Pymunk world, read back from its shapes
(:class:`sweeper_env.world.WorldGeometry`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from sweeper_env.env.episode import Episode, RobotState, episode_summary
from sweeper_env.env.sweeper import STRAIGHT, SweeperEnv
from sweeper_env.planner.potential import GoalPotential, bilinear_batch, fill, first_corner_batch
from sweeper_env.robot import integrate_batch, speed_limit
from sweeper_env import geometry

#: Per-step info entries, as arrays over the sub-envs.
STEP_INFO = ("elapsed_time", "distance", "clearance", "speed", "speed_limit", "speed_limited", "cost", "stage")


class SweeperVectorEnv(VectorEnv):
    """``num_envs`` robots, each its own :class:`SweeperEnv` episode, stepped together.

    Takes every keyword of :class:`SweeperEnv` (except ``render_mode``; ``max_episode_steps`` comes from the
    registration as for the single env), plus ``autoreset_mode``
    (Gymnasium's: ``NEXT_STEP``, the default, or ``SAME_STEP``, which returns ``final_obs`` and
    ``final_info`` and is what Stable-Baselines3's adapter uses).
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 1, autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP, **kwargs: Any):
        if kwargs.get("render_mode") is not None:
            raise ValueError("SweeperVectorEnv does not render; render a SweeperEnv instead")
        kwargs.pop("render_mode", None)
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
        self.autoreset_mode = AutoresetMode(autoreset_mode)
        if self.autoreset_mode not in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
            raise ValueError(f"autoreset_mode must be NEXT_STEP or SAME_STEP, got {self.autoreset_mode}")
        self.metadata = {**self.metadata, "autoreset_mode": self.autoreset_mode}
        self.num_envs = int(num_envs)
        self.envs = [SweeperEnv(**kwargs) for _ in range(self.num_envs)]
        base = self.envs[0]
        self.world = base.new_world()
        for env in self.envs:
            env.world = self.world  # one Pymunk space for all: the obstacles are static
        self.scene, self.v0, self.k_max, self.dt = base.scene, base.v0, base.k_max, base.dt
        self.diagonal, self.lidar_range, self.observation = base.diagonal, base.lidar_range, base.observation
        self.base = base
        self.max_episode_steps = base.max_episode_steps
        self.single_observation_space = base.observation_space
        self.single_action_space = base.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        n = self.num_envs
        self.x, self.y, self.heading = np.zeros(n), np.zeros(n), np.zeros(n)
        self.speed, self.curvature = np.zeros(n), np.zeros(n)
        self.stage, self.steps = np.zeros(n, int), np.zeros(n, int)
        self.time, self.distance, self.cost = np.zeros(n), np.zeros(n), np.zeros(n)
        self.here, self.min_clearance, self.potential = np.zeros(n), np.zeros(n), np.zeros(n)
        self.time_limit, self.penalty = np.zeros(n), np.zeros(n)
        self.episodes: list[Episode | None] = [None] * n
        self.episodes_started = np.zeros(n, bool)
        n_targets = 1 if base.task_points is None else len(base.task_points) - 1
        self.targets = np.zeros((n, n_targets, 2))
        self.n_targets = np.full(n, n_targets)
        self._departures = base.planner.departures(base.field_spacing)
        # Grid values of the potentials in use, one row per distinct leg potential (the sub-envs of a fixed
        # task share theirs; a drawn goal has its own), so that every robot's corners are one gather.
        self._values = np.full((0, int(np.prod(self._departures.shape))), np.nan)
        # and, for the route hint, where each grid point's route first touches a clearance circle
        self._first = np.full((0, self._values.shape[1], 2), np.nan) if base.route_hint else None
        self._row_of: dict[int, int] = {}  # id(GoalPotential) -> row
        self._row_leg: list = []  # row -> GoalPotential (None when free)
        self._row_refs: list[int] = []
        self._free_rows: list[int] = []
        self._env_rows = np.zeros((n, n_targets), int)  # each sub-env's row per stage
        self._rest = np.zeros((n, n_targets))  # the remaining legs' length after each stage
        self._autoreset = np.zeros(n, bool)

    # -- views the observation parts read --------------------------------------------------------------

    def goal_point(self) -> np.ndarray:
        """The target each robot's step was aimed at (before a stage advance)."""
        return self._aimed

    def next_target(self) -> np.ndarray:
        k = np.minimum(self.stage, self.n_targets - 1)
        return self.targets[np.arange(self.num_envs), k]

    def goal_pair(self) -> tuple[np.ndarray, np.ndarray]:
        centre, half = self.base._goal_scale
        return (np.stack([self.x, self.y], axis=1) - centre) / half, (self.next_target() - centre) / half

    def lidar_ranges(self) -> np.ndarray:
        return self.world.lidars(self.x, self.y, self.heading, self.base.n_rays, self.lidar_range, self.base.lidar_fov,
                                 outside=self.here >= 0)

    # -- episodes --------------------------------------------------------------------------------------

    def reset(self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None):
        seeds = [None] * self.num_envs if seed is None else ([seed + i for i in range(self.num_envs)] if isinstance(seed, int) else list(seed))
        if len(seeds) != self.num_envs:
            raise ValueError(f"seed must be an int or {self.num_envs} seeds, got {len(seeds)}")
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        rows = np.arange(self.num_envs) if mask is None else np.flatnonzero(np.asarray(mask, bool))
        self._start(rows, [seeds[i] for i in rows], options)
        self._autoreset[rows] = False
        return self.observation.observe_batch(self), _masked({int(i): self._reset_info(int(i)) for i in rows}, self.num_envs)

    def _reset_info(self, i: int) -> dict:
        """What :meth:`SweeperEnv.reset` returns as info, for sub-env ``i``."""
        ep = self.episodes[i]
        return {"elapsed_time": 0.0, "distance": 0.0, "clearance": float(self.here[i]), "cost": 0.0,
                "start": np.asarray(ep.start, float), "start_heading": ep.heading, "goal": np.asarray(ep.goal, float),
                "start_distance": ep.start_distance}

    def _start(self, rows: np.ndarray, seeds: list | None = None, options: dict | None = None) -> None:
        """Draw the next episodes of sub-envs ``rows`` (as their SweeperEnvs would) and place the robots.

        The drawn goals' potentials are built together, and their start cells filled together: one
        batched clearance check each instead of one per sub-env.
        """
        rows = [int(i) for i in rows]
        seeds = seeds or [None] * len(rows)
        drawn = [self.envs[i].draw_episode(seed, options) for i, seed in zip(rows, seeds)]
        shared = [self.envs[i].shared_potential(d[0]) for i, d in zip(rows, drawn)]
        own = [k for k, p in enumerate(shared) if p is None]
        if own:
            targets = [np.asarray(drawn[k][0][1:], float) for k in own]
            legs = GoalPotential.many(self._departures, np.concatenate(targets))
            first = np.cumsum([0] + [len(t) for t in targets])
            for m, k in enumerate(own):
                shared[k] = self.envs[rows[k]].new_potential(drawn[k][0], legs[first[m]:first[m + 1]])
            starts = [drawn[k][0][0] for k in own]
            fill([shared[k].legs[0] for k in own], [shared[k].legs[0].block(*self._cell(p)) for k, p in zip(own, starts)])
        episodes = [self.envs[i].finish_episode(d, p) for i, d, p in zip(rows, drawn, shared)]
        here = self.world.clearances(np.array([ep.start for ep in episodes]).reshape(-1, 2))
        for i, ep, h in zip(rows, episodes, here):
            self._place(i, ep, float(h))

    def _cell(self, point) -> tuple[int, int]:
        nx, ny = self._departures.shape
        px = min(max((point[0] - self._departures.origin[0]) / self._departures.spacing, 0.0), nx - 1 - 1e-9)
        py = min(max((point[1] - self._departures.origin[1]) / self._departures.spacing, 0.0), ny - 1 - 1e-9)
        return int(px), int(py)

    def _place(self, i: int, ep: Episode, here: float) -> None:
        """Put sub-env ``i``'s robot at the start of episode ``ep``."""
        self.episodes[i] = ep
        self.x[i], self.y[i], self.heading[i] = float(ep.start[0]), float(ep.start[1]), ep.heading
        self.speed[i] = self.curvature[i] = self.time[i] = self.distance[i] = self.cost[i] = 0.0
        self.stage[i] = self.steps[i] = 0
        self.targets[i] = np.asarray(ep.targets)
        self.time_limit[i], self.penalty[i] = ep.time_limit, ep.penalty
        tour = ep.distance_to_go
        self._rest[i] = tour.rest
        if self.episodes_started[i]:
            for r in self._env_rows[i]:
                self._release(int(r))
        self._env_rows[i] = [self._hold(leg) for leg in tour.legs]
        self.episodes_started[i] = True
        self.here[i] = self.min_clearance[i] = here
        self.potential[i] = ep.start_distance

    def _hold(self, leg) -> int:
        """The row holding ``leg``'s grid values (copied in the first time; kept while some env uses it)."""
        row = self._row_of.get(id(leg))
        if row is None:
            if self._free_rows:
                row = self._free_rows.pop()
            else:
                row = len(self._row_leg)
                grow = max(len(self._row_leg), 1)
                self._values = np.vstack([self._values, np.full((grow, self._values.shape[1]), np.nan)])
                if self._first is not None:
                    self._first = np.concatenate([self._first, np.full((grow, *self._first.shape[1:]), np.nan)])
                self._row_leg += [None] * grow
                self._row_refs += [0] * grow
                self._free_rows += list(range(len(self._row_leg) - 1, row, -1))
            self._values[row] = leg.values
            if self._first is not None:
                self._first[row] = leg.first
            self._row_of[id(leg)] = row
            self._row_leg[row] = leg
        self._row_refs[row] += 1
        return row

    def _release(self, row: int) -> None:
        self._row_refs[row] -= 1
        if self._row_refs[row] == 0:
            del self._row_of[id(self._row_leg[row])]
            self._row_leg[row] = None
            self._free_rows.append(row)

    def _potentials(self) -> np.ndarray:
        """The shaping potential at every robot's position, for its current stage."""
        k = np.minimum(self.stage, self.n_targets - 1)
        everyone = np.arange(self.num_envs)
        rows = self._env_rows[everyone, k]
        value = bilinear_batch(self._values, rows, self.x, self.y, self._departures, lambda r: self._row_leg[r],
                               self._first)
        return value + self._rest[everyone, k]

    def route_corners(self) -> np.ndarray:
        """(N, 2): where each robot's shortest route to its next target first touches a clearance circle
        (the route hint's corner), gathered from the rows as the potentials are."""
        k = np.minimum(self.stage, self.n_targets - 1)
        everyone = np.arange(self.num_envs)
        return first_corner_batch(self._values, self._first, self._env_rows[everyone, k], self.x, self.y,
                                  self._departures, lambda r: self._row_leg[r], self.targets[everyone, k])

    # -- step ------------------------------------------------------------------------------------------

    def step(self, actions):
        n = self.num_envs
        a = np.asarray(actions)
        if a.dtype.kind not in "fiu" or a.shape != (n, 2):
            raise ValueError(f"actions must be real numbers of shape ({n}, 2), got {a.dtype} {a.shape}")
        a = a.astype(np.float64)
        if not np.isfinite(a).all():
            raise ValueError(f"actions must be finite; sub-envs {np.flatnonzero(~np.isfinite(a).all(axis=1)).tolist()} are not")
        a = np.clip(a, -1.0, 1.0)
        a[np.abs(a[:, 1]) < STRAIGHT, 1] = 0.0
        resetting = self._autoreset.copy() if self.autoreset_mode == AutoresetMode.NEXT_STEP else np.zeros(n, bool)
        live = ~resetting
        # action -> command (speed, curvature, rollover limit)
        speed = (a[:, 0] + 1.0) * 0.5 * self.v0
        curvature = a[:, 1] * self.k_max
        with np.errstate(divide="ignore"):
            limit = np.where(curvature != 0.0, speed_limit(1.0 / np.abs(curvature), self.v0), self.v0)
        rollover = speed > limit * (1.0 + 1e-9)
        limited = rollover & self.base.speed_limiter
        speed = np.where(limited, limit, speed)
        rollover &= ~limited
        # motion: drive the period, stopping where the next target is reached
        length = speed * self.dt
        start = np.stack([self.x, self.y], axis=1)
        self._aimed = self.next_target()
        reach = geometry.first_within_batch(start, self.heading, curvature, length, self._aimed, self.base.goal_tolerance)
        reached = np.isfinite(reach)
        moved = np.where(reached, reach, length)
        clearance = self.world.motion_clearances(start, self.heading, curvature, moved)
        moving = speed > 0
        elapsed = np.where(moving, moved / np.where(moving, speed, 1.0), self.dt)
        ex, ey, eh = integrate_batch(self.x, self.y, self.heading, speed, curvature, elapsed)
        ex, ey, eh = np.where(moving, ex, self.x), np.where(moving, ey, self.y), np.where(moving, eh, self.heading)
        collision = clearance < self.base.clearance_limit - 1e-9
        out = (moved > 0) & ~_inside(start, self.heading, curvature, moved, self.scene.bounds)
        violation = collision | rollover | out
        # advance (the resetting sub-envs are left as they are: they restart below)
        m = live
        self.steps[m] += 1
        self.x[m], self.y[m], self.heading[m] = ex[m], ey[m], eh[m]
        self.speed[m], self.curvature[m] = speed[m], curvature[m]
        self.time[m] += elapsed[m]
        self.distance[m] += moved[m]
        self.here[m] = self.world.clearances(np.stack([ex[m], ey[m]], axis=1))
        self.min_clearance[m] = np.minimum(np.minimum(self.min_clearance[m], self.here[m]), clearance[m])
        cost = collision.astype(float) + rollover + out
        self.cost[m] += cost[m]
        terminate_on = self.base.terminate_on_violation
        advance = m & reached & ~(violation & terminate_on)
        self.stage[advance] += 1
        goal = m & (self.stage == self.n_targets)
        # reward terms
        potential = np.where(goal, 0.0, self._potentials())
        potential = np.where(np.isfinite(potential), potential, self.potential + moved)
        shaping = self.base.shaping * (self.potential - potential) / self.v0
        self.potential = np.where(m, potential, self.potential)
        # termination
        failed = m & violation & terminate_on
        terminated = failed | (goal & ~failed)
        truncated = m & ~terminated & ((self.time >= self.time_limit - 1e-9) | (self.steps >= self.max_episode_steps))
        penalty = np.where(failed, -self.penalty, 0.0)
        near = -self.base.near_cost(clearance, elapsed)
        rewards = np.where(m, -elapsed + shaping + near + penalty, 0.0)
        infos = {
            "elapsed_time": self.time.copy(), "distance": self.distance.copy(), "clearance": self.here.copy(),
            "speed": speed, "speed_limit": limit, "speed_limited": limited, "cost": cost, "stage": self.stage.copy(),
            "reward_terms": {"time": -elapsed, "shaping": shaping, "near": near, "penalty": penalty},
        }
        for key in STEP_INFO + ("reward_terms",):
            infos[f"_{key}"] = m.copy()
        causes = np.where(failed, np.where(collision, "collision", np.where(rollover, "rollover", "out_of_bounds")),
                          np.where(goal, "goal", np.where(truncated, "time_limit", "")))
        done = terminated | truncated
        summaries = {int(i): self._summary(int(i), str(causes[i])) for i in np.flatnonzero(done)}
        obs = None
        if self.autoreset_mode == AutoresetMode.SAME_STEP and done.any():
            final_obs = self.observation.observe_batch(self)
            infos["final_obs"] = np.array([None] * n, dtype=object)
            infos["_final_obs"] = done.copy()
            for i in np.flatnonzero(done):
                infos["final_obs"][i] = final_obs[i] if not isinstance(final_obs, dict) else {k: v[i] for k, v in final_obs.items()}
            infos["final_info"] = _masked(summaries, n)
            infos["_final_info"] = done.copy()
            self._start(np.flatnonzero(done))
        else:
            _merge(infos, _masked(summaries, n))
        self._start(np.flatnonzero(resetting))
        resets = {int(i): self._reset_info(int(i)) for i in np.flatnonzero(resetting)}
        if resets:  # as Gymnasium's vector envs do: a restarting sub-env's info is its reset info
            _merge(infos, _masked(resets, n))
        self._autoreset = done if self.autoreset_mode == AutoresetMode.NEXT_STEP else np.zeros(n, bool)
        if obs is None:
            obs = self.observation.observe_batch(self)
        if self.observation.layout == "goal":  # the sparse reward of SweeperEnv.compute_reward, batched
            achieved = np.stack([self.x, self.y], axis=1)
            reached = np.hypot(*(achieved - self.goal_point()).T) <= self.base.goal_tolerance + 1e-9
            rewards = np.where(m, np.where(reached | goal, 0.0, -self.dt) + penalty, 0.0)
        return obs, rewards, terminated, truncated, infos

    def _summary(self, i: int, cause: str) -> dict:
        state = RobotState(self.x[i], self.y[i], self.heading[i], distance=float(self.distance[i]),
                           time=float(self.time[i]), cost=float(self.cost[i]), min_clearance=float(self.min_clearance[i]))
        return episode_summary(state, self.episodes[i], cause, self.base.optimal_time_kind)

    def close_extras(self, **kwargs: Any) -> None:
        for env in self.envs:
            env.close()


def _masked(rows: dict[int, dict], n: int) -> dict:
    """Per-env dicts {i: {key: value}} as Gymnasium's vector info: {key: array, "_key": mask}."""
    out: dict = {}
    for i, info in rows.items():
        for key, value in info.items():
            if key not in out:
                out[key] = _array_for(value, n)
                out[f"_{key}"] = np.zeros(n, bool)
            out[key][i] = value
            out[f"_{key}"][i] = True
    return out


def _merge(infos: dict, extra: dict) -> None:
    """Add batched ``extra`` into batched ``infos``: where both have a key, only ``extra``'s masked entries."""
    for key, value in extra.items():
        if key.startswith("_") or key not in infos:
            infos[key] = value
            continue
        mask = extra[f"_{key}"]
        if infos[key].dtype != value.dtype:
            infos[key] = infos[key].astype(object)
        infos[key][mask] = value[mask]
        infos[f"_{key}"] = infos[f"_{key}"] | mask
    for key in extra:
        if key.startswith("_") and key[1:] not in infos:
            infos[key] = extra[key]


def _array_for(value, n: int) -> np.ndarray:
    if isinstance(value, np.ndarray):
        return np.zeros((n, *value.shape), value.dtype)
    return np.zeros(n, dtype=object if isinstance(value, str) else type(value))


def _inside(start: np.ndarray, heading: np.ndarray, curvature: np.ndarray, length: np.ndarray, bounds) -> np.ndarray:
    """:func:`sweeper_env.pieces.inside_bounds` of N constant-curvature motions, with the same arithmetic."""
    x0, y0, x1, y1 = bounds
    tol = 1e-9

    def inside(px, py):
        return (x0 - tol <= px) & (px <= x1 + tol) & (y0 - tol <= py) & (py <= y1 + tol)

    ok = inside(start[:, 0], start[:, 1])
    line = curvature == 0.0
    cos_h, sin_h = np.cos(heading), np.sin(heading)
    ok &= ~line | inside(start[:, 0] + length * cos_h, start[:, 1] + length * sin_h)
    # straight motions give infinite radii (and NaN centres) below; np.where takes their rows from ``ok``
    with np.errstate(divide="ignore", invalid="ignore"):
        r = 1.0 / np.abs(curvature)
        d = np.where(curvature > 0, 1.0, -1.0)
        cx, cy = start[:, 0] + d * r * -sin_h, start[:, 1] + d * r * cos_h
        a0 = heading - d * math.pi / 2
        sweep = d * length / np.where(line, 1.0, r)
        a1 = a0 + sweep
        arc_ok = inside(cx + r * np.cos(a0), cy + r * np.sin(a0)) & inside(cx + r * np.cos(a1), cy + r * np.sin(a1))
        for k, (ex, ey) in enumerate(((1, 0), (0, 1), (-1, 0), (0, -1))):
            covered = ((k * math.pi / 2 - a0) * d) % (2 * math.pi) <= np.abs(sweep)
            arc_ok &= ~covered | inside(cx + ex * r, cy + ey * r)
    return np.where(line, ok, arc_ok)
