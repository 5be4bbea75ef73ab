"""Training settings: RL Baselines3 Zoo hyper-parameter files, train.py's own settings (``train.yml``), and
the ``key:value`` flags that override both, read as the Zoo reads them."""

from __future__ import annotations

import argparse
import ast
from pathlib import Path
from typing import Callable

import yaml

#: The agents package's folder: hyperparams/ALGO.yml and train.yml live here (in a checkout and installed).
AGENTS_DIR = Path(__file__).parent
#: Keys of a Zoo section that are not arguments of the algorithm's constructor.
ZOO_KEYS = ("n_timesteps", "n_envs", "policy", "normalize", "noise_type", "noise_std")


def _literal(text: str):
    try:
        return ast.literal_eval(text)
    except (ValueError, SyntaxError):
        return text  # a bare word is a string, as in the Zoo


class StoreDict(argparse.Action):
    """``key:value`` pairs into a dict (values read as Python literals), like the RL Zoo's flags."""

    def __call__(self, parser, namespace, values, option_string=None):
        out = {}
        for item in values:
            key, sep, value = item.partition(":")
            if not sep or not key:
                parser.error(f"{option_string} takes key:value pairs, got {item!r}")
            out[key] = _literal(value)
        setattr(namespace, self.dest, out)


def load_hyperparams(env_id: str, file: Path) -> dict:
    """The Zoo section of ``env_id`` in ``file``, with ``policy_kwargs`` evaluated as the Zoo does."""
    data = yaml.safe_load(file.read_text()) or {}
    if env_id not in data:
        raise ValueError(f"{file} has no section {env_id!r}; it has {sorted(data)}")
    return zoo_values(dict(data[env_id]))


def zoo_values(params: dict) -> dict:
    """``policy_kwargs`` and ``normalize`` written as ``dict(...)`` strings, evaluated as the Zoo does (from
    the file or from ``--hyperparams``); a string that is not such an expression is a ValueError naming it."""
    for key in ("policy_kwargs", "normalize"):
        if isinstance(params.get(key), str):
            try:
                params[key] = eval(params[key], {"__builtins__": {}, "dict": dict})  # the RL Zoo's convention
            except Exception as exc:  # any error of the expression means the setting is unusable
                raise ValueError(f"{key}: {params[key]!r} is not a dict(...) expression ({exc})") from None
    return params


def train_settings(env_id: str, file: Path = AGENTS_DIR / "train.yml") -> dict:
    data = yaml.safe_load(file.read_text()) or {}
    return dict(data.get(env_id, {}))


def count_type(minimum: int, maximum: int | None = None) -> Callable[[str], int]:
    """An argparse type: a whole number in [minimum, maximum], else an error naming the option."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
        if value < minimum or (maximum is not None and value > maximum):
            limit = f">= {minimum}" if maximum is None else f"in [{minimum}, {maximum}]"
            raise argparse.ArgumentTypeError(f"must be {limit}, got {value}")
        return value
    return parse
