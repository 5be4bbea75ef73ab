"""SweeperVectorEnv: N robots stepped together, the same episodes as N SweeperEnvs.

``gym.make_vec("sweeper_env/Sweeper-v0", num_envs=N, vectorization_mode="vector_entry_point", **kwargs)``
builds it. It is the :class:`~sweeper_env.env.core.SweeperCore` of N robots with Gymnasium's vector
conventions around it: a random generator per sub-env (sub-env i seeded s + i plays exactly the episodes
of a single env seeded s + i), batched infos with masks, and autoreset. Every rule of the step is the
core's; this module holds none of its own.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from sweeper_env.env.config import EnvConfig
from sweeper_env.env.core import CAUSES, SweeperCore
from sweeper_env.env.sweeper import observation_of

#: Per-step info entries, as arrays over the sub-envs.
STEP_INFO = ("elapsed_time", "distance", "clearance", "speed", "speed_limit", "speed_limited", "cost", "stage")


class SweeperVectorEnv(VectorEnv):
    """``num_envs`` robots, each its own episode, stepped together.

    Takes every keyword of :class:`~sweeper_env.env.SweeperEnv` (except ``render_mode``; ``max_episode_steps``
    comes from the registration as for the single env), plus ``autoreset_mode`` (Gymnasium's: ``NEXT_STEP``,
    the default, or ``SAME_STEP``, which returns ``final_obs`` and ``final_info`` and is what
    Stable-Baselines3's adapter uses).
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
        self.config = EnvConfig.from_kwargs(**kwargs)
        self.core = SweeperCore(self.config, self.num_envs)
        self.scene, self.world = self.config.scene, self.core.world
        self.observation = observation_of(self.config)
        self.single_observation_space = self.observation.space
        self.single_action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._rngs: list[np.random.Generator | None] = [None] * self.num_envs  # one per sub-env, as a SweeperEnv's
        self._autoreset = np.zeros(self.num_envs, bool)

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
        mask = options.pop("reset_mask", None)
        rows = np.arange(n) if mask is None else np.flatnonzero(np.asarray(mask, bool))
        self._start(rows, [seeds[i] for i in rows], options)
        self._autoreset[rows] = False
        return self.observation.observe(self.core), _masked({int(i): self._reset_info(int(i)) for i in rows}, n)

    def _rng(self, i: int, seed: int | None) -> np.random.Generator:
        """Sub-env ``i``'s generator, seeded as ``gym.Env.reset(seed=...)`` seeds a single env's."""
        if seed is not None or self._rngs[i] is None:
            self._rngs[i], _ = seeding.np_random(seed)
        return self._rngs[i]

    def _start(self, rows, seeds: list | None = None, options: dict | None = None) -> None:
        rows = [int(i) for i in rows]
        if rows:
            seeds = seeds or [None] * len(rows)
            self.core.start(rows, [self.core.sampler.draw(self._rng(i, s), options) for i, s in zip(rows, seeds)])

    def _reset_info(self, i: int) -> dict:
        """What :meth:`SweeperEnv.reset` returns as info, for sub-env ``i``."""
        ep = self.core.episodes[i]
        return {"elapsed_time": 0.0, "distance": 0.0, "clearance": float(self.core.here[i]), "cost": 0.0,
                "start": np.asarray(ep.start, float), "start_heading": ep.heading, "goal": np.asarray(ep.goal, float),
                "start_distance": ep.start_distance}

    # -- step ------------------------------------------------------------------------------------------

    def step(self, actions):
        n, core = self.num_envs, self.core
        a = np.asarray(actions)
        if a.dtype.kind not in "fiu" or a.shape != (n, 2):
            raise ValueError(f"actions must be real numbers of shape ({n}, 2), got {a.dtype} {a.shape}")
        a = a.astype(np.float64)
        if not np.isfinite(a).all():
            raise ValueError(f"actions must be finite; sub-envs {np.flatnonzero(~np.isfinite(a).all(axis=1)).tolist()} are not")
        resetting = self._autoreset.copy() if self.autoreset_mode == AutoresetMode.NEXT_STEP else np.zeros(n, bool)
        live = ~resetting
        s = core.step(a, live)
        rewards = s.reward
        if self.observation.layout == "goal":  # the sparse reward of SweeperEnv.compute_reward, batched
            achieved, _ = core.goal_pair()
            centre, half = core.rows.goal_scale
            rewards = np.where(live, core.goal_reward(achieved, (s.aimed - centre) / half, s.cost, core.penalty), 0.0)
        infos = {"elapsed_time": core.time.copy(), "distance": core.distance.copy(), "clearance": core.here.copy(),
                 "speed": s.speed, "speed_limit": s.limit, "speed_limited": s.limited, "cost": s.cost,
                 "stage": core.stage.copy(), "reward_terms": s.terms}
        for key in STEP_INFO + ("reward_terms",):
            infos[f"_{key}"] = live.copy()
        terminated, truncated = s.terminated, s.truncated
        done = terminated | truncated
        summaries = {int(i): core.summary(int(i), CAUSES[int(s.cause[i])]) for i in np.flatnonzero(done)}
        if self.autoreset_mode == AutoresetMode.SAME_STEP and done.any():
            final_obs = self.observation.observe(core)
            infos["final_obs"] = np.array([None] * n, dtype=object)
            infos["_final_obs"] = done.copy()
            for i in np.flatnonzero(done):
                infos["final_obs"][i] = self.observation.row(final_obs, int(i))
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
        return self.observation.observe(core), rewards, terminated, truncated, infos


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
