"""SweeperVectorEnv: N robots stepped together, the same episodes as N SweeperEnvs.

``gym.make_vec("sweeper_env/Sweeper-v0", num_envs=N, vectorization_mode="vector_entry_point", **kwargs)``
builds it. It is the :class:`~sweeper_env.env.core.SweeperCore` of N robots with Gymnasium's vector
conventions around it: a random generator per sub-env (sub-env i seeded s + i plays exactly the episodes
of a single env seeded s + i), batched infos with masks, and autoreset. Every rule of the step is the
core's; this module holds none of its own.
"""

from __future__ import annotations

from functools import partial
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from sweeper_env.env.config import EnvConfig
from sweeper_env.env.core import SweeperCore
from sweeper_env.env.episode import Cause
from sweeper_env.env.sweeper import observation_of



class SweeperVectorEnv(VectorEnv):
    """``num_envs`` robots, each its own episode, stepped together.

    Takes every keyword of :class:`~sweeper_env.env.SweeperEnv` (except ``render_mode``; ``max_episode_steps``
    comes from the registration as for the single env), plus ``autoreset_mode`` (Gymnasium's: ``NEXT_STEP``,
    the default, or ``SAME_STEP``, which returns ``final_obs`` and ``final_info`` and is what
    Stable-Baselines3's adapter uses).
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(self, num_envs: int = 1, autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP, **kwargs: Any):
        render_mode = kwargs.pop("render_mode", None)
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"SweeperVectorEnv renders render_mode='rgb_array' (a frame per sub-env), got {render_mode!r}")
        self.render_mode = render_mode
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
        self.autoreset_mode = AutoresetMode(autoreset_mode)
        if self.autoreset_mode not in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
            raise ValueError(f"autoreset_mode must be NEXT_STEP or SAME_STEP, got {self.autoreset_mode}")
        self.metadata = {**self.metadata, "autoreset_mode": self.autoreset_mode}
        self.num_envs = int(num_envs)
        self.config = EnvConfig.from_kwargs(**kwargs)
        if self.config.scenes is not None:
            raise ValueError("SweeperVectorEnv steps N robots in one world; a scene distribution gives each sub-env a "
                             "world of its own: build it with gym.make_vec(..., vectorization_mode='vector_entry_point') "
                             "or sweeper_env.env.vector.make_vector_env")
        self.core = SweeperCore(self.config, self.num_envs)
        self.scene, self.world = self.config.scene, self.core.world
        self.observation = observation_of(self.config)
        self.single_observation_space = self.observation.space
        self.single_action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._rngs: list[np.random.Generator | None] = [None] * self.num_envs  # one per sub-env, as a SweeperEnv's
        self._autoreset = np.zeros(self.num_envs, bool)  # the sub-envs that restart at the next step (next-step mode)
        self._restarts = False  # whether any does
        self._everyone = np.arange(self.num_envs)
        self._trails: list[list] | None = [[] for _ in range(self.num_envs)] if render_mode else None
        self._renderer = None

    @property
    def episodes(self) -> list:
        """Each sub-env's current episode (None before its first reset)."""
        return list(self.core.episodes)

    # -- episodes --------------------------------------------------------------------------------------

    def reset(self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None):
        n = self.num_envs
        seeds = [None] * n if seed is None else ([seed + i for i in range(n)] if isinstance(seed, int) else list(seed))
        if len(seeds) != n:
            raise ValueError(f"seed must be an int or {n} seeds, got {len(seeds)}")
        options = dict(options or {})
        if "scene" in options or "scene_seed" in options:
            raise ValueError("SweeperVectorEnv's sub-envs share one world: reset options 'scene' and 'scene_seed' are "
                             "for a single env, or for a scene distribution's vector env (make_vector_env)")
        mask = options.pop("reset_mask", None)
        rows = np.arange(n) if mask is None else np.flatnonzero(np.asarray(mask, bool))
        self._start(rows, [seeds[i] for i in rows], options)
        self._autoreset[rows] = False
        self._restarts = bool(self._autoreset.any())
        return self.observation.observe(self.core), _with_masks(self.core.infos(None, rows), rows, n)

    def _rng(self, i: int, seed: int | None) -> np.random.Generator:
        """Sub-env ``i``'s generator, seeded as ``gym.Env.reset(seed=...)`` seeds a single env's."""
        if seed is not None or self._rngs[i] is None:
            self._rngs[i], _ = seeding.np_random(seed)
        return self._rngs[i]

    def _start(self, rows, seeds: list | None = None, options: dict | None = None) -> None:
        rows = [int(i) for i in rows]
        if rows:
            seeds = seeds or [None] * len(rows)
            self.core.start(rows, self.core.sampler.draw_many([self._rng(i, s) for i, s in zip(rows, seeds)], options))
            if self._trails is not None:
                for i in rows:
                    self._trails[i] = [(float(self.core.x[i]), float(self.core.y[i]))]

    # -- rendering ------------------------------------------------------------------------------------

    def render(self):
        """With ``render_mode="rgb_array"``: one frame (600 x 600 x 3) per sub-env, as Gymnasium's vector envs
        give them (its vector ``RecordVideo`` tiles them)."""
        if self.render_mode is None:
            from gymnasium import logger

            logger.warn("render() called without a render_mode; pass render_mode='rgb_array'")
            return None
        if self._renderer is None:
            from sweeper_env.env.render import Renderer  # pygame only when rendering

            self._renderer = Renderer(self.scene, "rgb_array", self.metadata["render_fps"])
        ranges = self.core.lidar_ranges()
        return tuple(self._renderer.draw(_SubEnv(self, i, ranges[i])) for i in range(self.num_envs))

    def close_extras(self, **kwargs: Any) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # -- step ------------------------------------------------------------------------------------------

    def step(self, actions):
        n, core = self.num_envs, self.core
        a = np.asarray(actions)
        if a.dtype.kind not in "fiu" or a.shape != (n, 2):
            raise ValueError(f"actions must be real numbers of shape ({n}, 2), got {a.dtype} {a.shape}")
        a = a.astype(np.float64)
        if not np.isfinite(a).all():
            raise ValueError(f"actions must be finite; sub-envs {np.flatnonzero(~np.isfinite(a).all(axis=1)).tolist()} are not")
        next_step = self.autoreset_mode == AutoresetMode.NEXT_STEP
        resetting = self._autoreset if next_step and self._restarts else None  # None: no sub-env restarts
        live = None if resetting is None else ~resetting
        s = core.step(a, live)  # None: every robot (the core's quicker path)
        rewards = s.reward
        if self.observation.layout == "goal":  # the sparse reward of SweeperEnv.compute_reward, batched
            achieved, _ = core.goal_pair()
            centre, half = core.rows.goal_scale
            rewards = core.goal_reward(achieved, (s.aimed - centre) / half, s.cost, core.penalty)
            rewards = rewards if live is None else np.where(live, rewards, 0.0)
        terminated, truncated = s.terminated, s.truncated
        done = terminated | truncated
        ended = np.flatnonzero(done) if done.any() else None
        infos = core.infos(s)  # every key for every sub-env: the schema of SweeperEnv's info
        for i in () if ended is None else ended:  # an episode's end: its summary
            for key, value in core.summary(int(i), Cause(int(s.cause[i]))).items():
                infos[key][i] = value
        if not next_step and ended is not None:
            final_obs = self.observation.observe(core)
            infos["final_obs"] = np.full(n, None, dtype=object)
            for i in ended:
                infos["final_obs"][i] = self.observation.row(final_obs, int(i))
            infos["final_info"] = _with_masks(_take(infos, ended), ended, n)
            infos["_final_obs"] = infos["_final_info"] = done.copy()
            self._start(ended)  # as Gymnasium's vector envs do: the step's info is then the new episode's reset info
            _put(infos, core.infos(None, ended), ended)
        if self._trails is not None:
            for i in range(n) if live is None else np.flatnonzero(live):
                self._trails[i].append((float(core.x[i]), float(core.y[i])))
        if resetting is not None:  # as Gymnasium's vector envs do: a restarting sub-env's info is its reset info
            restart = np.flatnonzero(resetting)
            self._start(restart)
            _put(infos, core.infos(None, restart), restart)
        infos = _with_masks(infos, self._everyone, n, full="final_info" not in infos)  # no nested dict: every entry is an array of n
        if next_step:
            self._autoreset, self._restarts = done, ended is not None
        return self.observation.observe(core), rewards, terminated, truncated, infos


def make_vector_env(num_envs: int = 1, autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP, **kwargs: Any) -> VectorEnv:
    """The registered ids' vector entry point: a :class:`SweeperVectorEnv` for one scene; for a scene distribution,
    where each sub-env draws a scene of its own at every reset, Gymnasium's ``SyncVectorEnv`` of ``num_envs``
    :class:`~sweeper_env.env.SweeperEnv` (the same seeding, sub-env i seeded s + i, and autoreset modes).

    One world per sub-env is what Gymnasium's own sync vector env gives; stepping N worlds in one compiled pass
    is not done yet (a drawn scene's reset costs milliseconds, far more than the batching would save).
    """
    from gymnasium.vector import SyncVectorEnv

    from sweeper_env.env.sweeper import SweeperEnv

    options = {k: v for k, v in kwargs.items() if k != "render_mode"}
    if EnvConfig.from_kwargs(**options).scenes is None:
        return SweeperVectorEnv(num_envs, autoreset_mode=autoreset_mode, **kwargs)
    if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
        raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
    return SyncVectorEnv([partial(SweeperEnv, **kwargs) for _ in range(int(num_envs))],
                         autoreset_mode=AutoresetMode(autoreset_mode))


class _SubEnv:
    """Sub-env ``i`` through the views the renderer reads of a SweeperEnv (episode, pose, state, trail, lidar)."""

    def __init__(self, venv: SweeperVectorEnv, i: int, ranges: np.ndarray):
        self.venv, self.i, self._ranges = venv, i, ranges

    @property
    def episode(self):
        return self.venv.core.episodes[self.i]

    @property
    def pose(self):
        c = self.venv.core
        return float(c.x[self.i]), float(c.y[self.i]), float(c.heading[self.i])

    @property
    def trail(self):
        return self.venv._trails[self.i]

    @property
    def state(self):
        return self.venv.core.robot_state(self.i)

    @property
    def lidar_geometry(self):
        from sweeper_env.world import ray_offsets

        cfg = self.venv.config
        return ray_offsets(cfg.n_rays, cfg.lidar_fov), cfg.lidar_range

    def lidar_ranges(self):
        return self._ranges


def _take(infos: dict, rows: np.ndarray) -> dict:
    """The entries of sub-envs ``rows`` of batched ``infos`` (flat: masks and final_* left out)."""
    return {k: v[rows] for k, v in infos.items()
            if not k.startswith("_") and not k.startswith("final_")}


def _put(infos: dict, values: dict, rows: np.ndarray) -> None:
    """Write batched ``values`` (flat, as the core's infos are) of sub-envs ``rows`` into ``infos``."""
    for key, value in values.items():
        infos[key][rows] = value


def _with_masks(values: dict, rows, n: int, full: bool = False) -> dict:
    """Batched infos of sub-envs ``rows`` as Gymnasium's vector info over ``n`` sub-envs: {key: array, "_key":
    mask}, nested dicts likewise; entries of other sub-envs are padded as Gymnasium's sync vector env pads
    them (zeros, or None for objects). The masks are rows of one array (each its own entries). ``full``: each
    entry is an array with a row for every sub-env already (a step's info, ``rows`` all): taken as it is."""
    rows = np.asarray(rows, int)
    every = len(rows) == n
    order, arrays, masks, flat = _mask_plan(values)
    out = dict.fromkeys(order)
    if full or (flat and every and all(len(values[key]) == n for key in arrays)):
        out.update(values)  # every sub-env's entry (a step's info): the arrays as they are
    else:
        for key, value in values.items():
            if isinstance(value, dict) and key[:1] != "_":
                out[key] = _with_masks(value, rows, n)
            elif key[:1] == "_" or (every and len(value) == n):
                out[key] = value
            else:
                padded = np.full(n, None, dtype=object) if value.dtype == object else np.zeros((n, *value.shape[1:]), value.dtype)
                padded[rows] = value
                out[key] = padded
    if every:
        table = np.ones((len(masks), n), bool)
    else:
        table = np.zeros((len(masks), n), bool)
        table[:, rows] = True
    out.update(zip(masks, table))
    return out


#: _with_masks's plans by the infos' keys (the same few at every step): (the output's keys in order, each key
#: followed by its mask; the keys of entries; the masks to add; whether no entry is a nested dict).
_MASK_PLANS: dict[tuple, tuple] = {}


def _mask_plan(values: dict) -> tuple:
    plan = _MASK_PLANS.get(keys := tuple(values))
    if plan is None:
        order, arrays, masks = [], [], []
        for key in values:
            order.append(key)
            if key[:1] == "_":
                continue
            arrays.append(key)
            if f"_{key}" not in values:
                order.append(f"_{key}")
                masks.append(f"_{key}")
        plan = _MASK_PLANS[keys] = (order, arrays, masks, not any(isinstance(v, dict) for v in values.values()))
    return plan
