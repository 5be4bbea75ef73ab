"""Building the model of a run: a trained model to go on from (``--trained-agent``), widened to observations
that append entries, and the reward statistics carried over with it."""

from __future__ import annotations

from pathlib import Path


def widens(file: Path, space) -> int:
    """How many observation entries ``space`` (a flat Box) appends to those the model in ``file`` was trained
    on, its first entries being the model's own, bounds and all (as an optional part such as the route hint
    adds its entries last); 0 when the spaces are the same or do not compare so."""
    import numpy as np
    from gymnasium import spaces
    from stable_baselines3.common.save_util import load_from_zip_file

    saved = load_from_zip_file(str(file), device="cpu", load_data=True)[0].get("observation_space")
    if not (isinstance(saved, spaces.Box) and isinstance(space, spaces.Box) and saved.shape != space.shape
            and len(saved.shape) == len(space.shape) == 1 and saved.shape[0] < space.shape[0]):
        return 0
    n = saved.shape[0]
    same = np.array_equal(saved.low, space.low[:n]) and np.array_equal(saved.high, space.high[:n])
    return space.shape[0] - n if same else 0


def widened(algo, file: Path, venv, extra: int, seed: int, tb_dir: str | None, kwargs: dict):
    """A new model of ``algo`` on ``venv``, whose observations append ``extra`` entries to the trained model's:
    its weights, with zero weights from the new entries, so the policy and value start as the model's own."""
    import torch
    from stable_baselines3.common.policies import ActorCriticPolicy

    old = algo.load(str(file), device="cpu")
    if not isinstance(old.policy, ActorCriticPolicy):
        raise ValueError(f"{file}: observations with {extra} more entries than the model's can only be added to an "
                         f"actor-critic policy (PPO, A2C), not to {type(old.policy).__name__}")
    model = algo(old.policy_class, venv, seed=seed, device="cpu", tensorboard_log=tb_dir, verbose=0,
                 policy_kwargs=dict(old.policy_kwargs), **kwargs)
    target, n = model.policy.state_dict(), old.observation_space.shape[0]
    for key, value in old.policy.state_dict().items():
        t = target[key]
        if t.shape == value.shape:
            t.copy_(value)
        elif t.ndim == 2 and t.shape == (value.shape[0], n + extra) and value.shape[1] == n:
            t.zero_()
            t[:, :n] = value  # a first layer: the new entries start with no weight
        else:
            raise ValueError(f"{file}: {key} has shape {tuple(value.shape)}, the widened policy's {tuple(t.shape)}")
    with torch.no_grad():
        model.policy.load_state_dict(target)
    return model


def load_trained(algo, file: Path, venv, seed: int, tb_dir: str | None, algo_kwargs: dict):
    """A trained model to go on from, on ``venv``, with this run's hyper-parameters and seed and its step count
    at 0 (the RL Zoo's --trained-agent). The network is the model's own: of ``policy_kwargs`` only
    ``log_std_init`` applies, and it resets a Gaussian policy's spread (a trained model's may be too wide
    for fine-tuning where a little noise collides). Where the env's observations append entries to the
    model's (an actor-critic policy trained without the route hint, say), the new entries get zero weights
    (:func:`widened`): the run starts from the model's behaviour and learns to use them.

    Raises ValueError where the model's observation or action space is not the env's otherwise.
    """
    import torch

    kwargs = {k: v for k, v in algo_kwargs.items() if k != "policy_kwargs"}
    extra = widens(file, venv.observation_space)
    if extra:
        model = widened(algo, file, venv, extra, seed, tb_dir, kwargs)
    else:
        model = algo.load(str(file), env=venv, device="cpu", tensorboard_log=tb_dir, seed=seed, verbose=0, **kwargs)
    model.num_timesteps = 0  # a new run: its steps, curve and checkpoints count from here
    log_std = (algo_kwargs.get("policy_kwargs") or {}).get("log_std_init")
    if log_std is not None:
        if not hasattr(model.policy, "log_std"):
            raise ValueError(f"policy_kwargs log_std_init: the {type(model.policy).__name__} of {file} has no log_std")
        with torch.no_grad():
            model.policy.log_std.fill_(float(log_std))
    return model


def carried_normalizer(file: Path, norm):
    """``norm`` (this run's VecNormalize) with the return statistics of the one pickled in ``file``, whose
    observations were fewer; refused where it normalised them (its statistics do not fit these)."""
    import pickle

    with open(file, "rb") as f:
        saved = pickle.load(f)
    if saved.norm_obs:
        raise ValueError(f"{file} normalises observations of shape {saved.obs_rms.mean.shape}; the env's are "
                         f"{norm.observation_space.shape}")
    norm.ret_rms = saved.ret_rms
    return norm
