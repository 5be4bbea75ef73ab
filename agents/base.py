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
    """A trained Stable-Baselines3 model, acting deterministically."""

    def __init__(self, model, kind: str):
        self.model = model
        self.kind = kind

    def act(self, obs, env) -> np.ndarray:
        action, _ = self.model.predict(obs, deterministic=True)
        return action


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
        return SB3Agent(sb3_class(name).load(str(model), device="cpu"), name)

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
