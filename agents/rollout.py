"""One rollout loop, for every agent and every caller: evaluation, imitation and the tracker's own runs."""

from __future__ import annotations

import numpy as np

from .base import Agent

#: An episode still running after this many steps is a bug (every episode has a time limit).
MAX_STEPS = 100_000


def rollout(env, agent: Agent, seed: int | None = None, options: dict | None = None,
            max_steps: int = MAX_STEPS) -> tuple[dict | None, np.ndarray]:
    """Run one episode of ``agent`` in ``env``: reset (with ``seed`` and ``options``), ``agent.reset(env)``,
    then ``agent.act`` until the episode ends. Returns (the last step's info, the trajectory (N, 2)); the
    info is None where the agent declined the episode (its ``reset`` returned False)."""
    obs, _ = env.reset(seed=seed, options=options)
    if agent.reset(env) is False:
        return None, np.array(env.unwrapped.trail)
    for _ in range(max_steps):
        obs, _, term, trunc, info = env.step(agent.act(obs, env))
        if term or trunc:
            return info, np.array(env.unwrapped.trail)
    raise RuntimeError(f"the episode did not end in {max_steps} steps")
