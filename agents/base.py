"""The agent protocol, and its Stable-Baselines3 adapter.

An agent is told when an episode starts (``reset(env)``, after ``env.reset``) and then maps an observation
to an action (``act(obs, env)``); ``env`` gives experts the public views they may read (pose, episode,
optimum). The kinds are named in :mod:`agents.registry`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np


class Agent:
    """The protocol: ``reset(env)`` at every episode start, ``act(obs, env) -> action`` every step."""

    kind: str = "agent"

    def reset(self, env):
        """A new episode has started in ``env``. Returning False says the agent cannot act in it (an expert
        with no path from the start): a rollout that asks (:func:`agents.rollout.rollout`) skips it."""

    def act(self, obs, env) -> np.ndarray:
        raise NotImplementedError


class SB3Agent(Agent):
    """A trained Stable-Baselines3 model, acting deterministically; ``normalizer`` (a ``VecNormalize`` that
    normalised observations in training) is applied to each observation first."""

    def __init__(self, model, kind: str, normalizer=None):
        self.model = model
        self.kind = kind
        self.normalizer = normalizer if normalizer is not None and normalizer.norm_obs else None

    def act(self, obs, env) -> np.ndarray:
        if self.normalizer is not None:
            obs = self.normalizer.normalize_obs(obs)
        action, _ = self.model.predict(obs, deterministic=True)
        return action


def normalizer_file(model: Path) -> Path | None:
    """The ``vecnormalize.pkl`` saved with ``model``: beside it (train.py's run folder), the one of the same
    step beside a checkpoint ``rl_model_N_steps.zip``, or in the folder of an RL Zoo run's settings."""
    model = Path(model)
    step = model.name.removeprefix("rl_model_").removesuffix("_steps.zip")
    same_step = [model.parent / f"rl_model_vecnormalize_{step}_steps.pkl"] if step.isdigit() else []
    found = [*same_step, model.parent / "vecnormalize.pkl", *sorted(model.parent.glob("*/vecnormalize.pkl"))]
    return next((f for f in found if f.exists()), None)
