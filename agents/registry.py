"""The registry of agent kinds: every kind evaluation, summaries and training can name, and how it is made.

A new kind is one entry of :data:`AGENTS`; a new Stable-Baselines3 algorithm is a name in
:data:`SB3_ALGORITHMS` (plus its ``hyperparams/NAME.yml``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from .base import Agent, SB3Agent, normalizer_file


#: Stable-Baselines3 algorithms train.py can train and evaluation can load, by name (:func:`register_algorithm`
#: adds one).
SB3_ALGORITHMS = ["ppo", "sac", "td3"]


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
    from .tracker import Tracker  # here: the tracker imports the planner, which a learned agent needs not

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


def register_algorithm(name: str, colour: str = "tab:gray") -> None:
    """Make the Stable-Baselines3 algorithm ``name`` (its class ``stable_baselines3.NAME.upper()``) trainable
    by train.py and loadable by evaluation; train.py reads its hyper-parameters from ``hyperparams/NAME.yml``
    (or ``--conf-file``)."""
    if name not in SB3_ALGORITHMS:
        SB3_ALGORITHMS.append(name)
    AGENTS[name] = AgentKind(name, True, _sb3(name), colour)


def make_agent(kind: str, model: Path | str | None = None) -> Agent:
    """An agent of ``kind`` (loading ``model`` for learned kinds)."""
    if kind not in AGENTS:
        raise ValueError(f"unknown agent {kind!r}; choose one of {list(AGENTS)}")
    return AGENTS[kind].make(None if model is None else Path(model))
