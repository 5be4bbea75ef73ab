"""A Stable-Baselines3 ``VecEnv`` over a Gymnasium vector env (such as ``SweeperVectorEnv``), so SB3
trains on the batched env directly: ``train.py`` uses it whenever ``--n-envs`` is above 1.

The vector env runs in Gymnasium's SAME_STEP autoreset mode; its batched infos become SB3's per-env info
dicts, a finished episode's last observation ``terminal_observation`` and its summary merged in, as
SB3's own ``DummyVecEnv`` reports them.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env.base_vec_env import VecEnv


class GymnasiumVecEnv(VecEnv):
    """SB3's VecEnv interface over a Gymnasium ``VectorEnv`` that autoresets in the same step."""

    def __init__(self, venv):
        if venv.metadata.get("autoreset_mode") != AutoresetMode.SAME_STEP:
            raise ValueError("GymnasiumVecEnv needs a vector env in SAME_STEP autoreset mode "
                             "(gym.make_vec(..., autoreset_mode=AutoresetMode.SAME_STEP))")
        self.venv = venv
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)
        self._actions: np.ndarray | None = None

    def reset(self):
        seed = self._seeds[0] if self._seeds and self._seeds[0] is not None else None
        obs, infos = self.venv.reset(seed=seed)
        self.reset_infos = _split(infos, self.num_envs)
        self._reset_seeds()
        self._reset_options()
        return obs

    def seed(self, seed: int | None = None):
        """Sub-env i gets ``seed + i`` at the next reset (as SB3's make_vec_env seeds its envs)."""
        self._seeds = [None if seed is None else seed + i for i in range(self.num_envs)]
        return self._seeds

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self):
        obs, rewards, terminated, truncated, infos = self.venv.step(self._actions)
        dones = terminated | truncated
        out = _split({k: v for k, v in infos.items() if k not in ("final_obs", "_final_obs", "final_info", "_final_info")},
                     self.num_envs)
        if "final_info" in infos:
            final = _split(infos["final_info"], self.num_envs)
            for i in np.flatnonzero(dones):
                out[i].update(final[i])
                out[i]["terminal_observation"] = infos["final_obs"][i]
        for i in range(self.num_envs):
            out[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
        return obs, rewards.astype(np.float32), dones, out

    def close(self) -> None:
        self.venv.close()

    def _targets(self, indices) -> list:
        return [self.venv.envs[i] for i in self._get_indices(indices)]

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return [getattr(env, attr_name) for env in self._targets(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        for env in self._targets(indices):
            setattr(env, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        return [getattr(env, method_name)(*method_args, **method_kwargs) for env in self._targets(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def get_images(self):
        return [None for _ in range(self.num_envs)]


def _split(infos: dict, n: int) -> list[dict]:
    """Gymnasium's batched info ({key: array, "_key": mask}, nested) as n per-env dicts."""
    out = [{} for _ in range(n)]
    for key, value in infos.items():
        if key.startswith("_"):
            continue
        mask = infos.get(f"_{key}", np.ones(n, bool))
        if isinstance(value, dict):
            inner = _split(value, n)
            for i in np.flatnonzero(mask):
                out[i][key] = inner[i]
            continue
        for i in np.flatnonzero(mask):
            item = value[i]
            out[i][key] = item.item() if isinstance(item, np.generic) else item
    return out
