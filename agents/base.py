"""Agents behind one protocol, and the registry that names them.

An agent is told when an episode starts (``reset(env)``, after ``env.reset``) and then maps an observation
to an action (``act(obs, env)``); ``env`` gives experts the public views they may read (pose, episode,
optimum). :data:`AGENTS` maps every agent kind to how it is made; evaluation, summaries and train.py look
kinds up there, so a new kind is one entry.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np


class Agent:
    """The protocol: ``reset(env)`` at every episode start, ``act(obs, env) -> action`` every step."""

    kind: str = "agent"

    def reset(self, env) -> None:
        """A new episode has started in ``env``."""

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


#: Stable-Baselines3 algorithms train.py can train and evaluation can load, by name.
SB3_ALGORITHMS = ("ppo", "sac", "td3")


def sb3_class(name: str):
    """The Stable-Baselines3 algorithm class called ``name`` (imported only when needed)."""
    import stable_baselines3

    if name not in SB3_ALGORITHMS:
        raise ValueError(f"unknown algorithm {name!r}; choose one of {list(SB3_ALGORITHMS)}")
    return getattr(stable_baselines3, name.upper())


@dataclass(frozen=True)
class AgentKind:
    """One registry entry: ``learned`` kinds load a model file, the others (experts) need none."""

    name: str
    learned: bool
    make: Callable[[Path | None], Agent]
    colour: str


def _tracker(_model=None) -> Agent:
    from .tracker import Tracker

    return Tracker()


def _sb3(name: str) -> Callable[[Path | None], Agent]:
    def make(model: Path | None) -> Agent:
        if model is None:
            raise ValueError(f"agent {name!r} needs a model file")
        import pickle

        normalizer, norm = None, normalizer_file(model)
        if norm is not None:
            with open(norm, "rb") as f:
                normalizer = pickle.load(f)
        return SB3Agent(sb3_class(name).load(str(model), device="cpu"), name, normalizer)

    return make


AGENTS: dict[str, AgentKind] = {
    "tracker": AgentKind("tracker", False, _tracker, "tab:blue"),
    "ppo": AgentKind("ppo", True, _sb3("ppo"), "tab:orange"),
    "sac": AgentKind("sac", True, _sb3("sac"), "tab:green"),
    "td3": AgentKind("td3", True, _sb3("td3"), "tab:purple"),
}


def make_agent(kind: str, model: Path | str | None = None) -> Agent:
    """An agent of ``kind`` (loading ``model`` for learned kinds)."""
    if kind not in AGENTS:
        raise ValueError(f"unknown agent {kind!r}; choose one of {list(AGENTS)}")
    return AGENTS[kind].make(None if model is None else Path(model))
