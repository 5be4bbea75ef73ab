"""Warm-start a policy by behaviour cloning the tracker, then DAgger: the policy drives, the tracker labels.

Round 0: the tracker drives with Gaussian noise on its actions, so the data covers states off the optimal
path; every visited state is labelled with the tracker's own (noise-free) action. The policy's
deterministic action is fitted to the labels by mean-squared error. Each DAgger round (Ross et al., 2011)
then lets the cloned policy drive new episodes, labels the states it reaches with the tracker's action
there, adds them to the data and fits again: the states a cloned policy drifts into are the ones it must
learn to recover from.
"""

from __future__ import annotations

import numpy as np
import torch

from .base import Agent
from .rollout import rollout
from .tracker import Tracker


class _Labelled(Agent):
    """Drives as ``driver`` (or the tracker) with noise of ``sigma`` on its actions, and keeps every state it
    meets with the tracker's (noise-free) action there: the data of one imitation episode."""

    def __init__(self, tracker: Tracker, driver, sigma: float, rng: np.random.Generator, obs: list, acts: list):
        self.tracker, self.driver, self.sigma, self.rng, self.obs, self.acts = tracker, driver, sigma, rng, obs, acts

    def reset(self, env):
        return self.tracker.reset(env) is not None  # no expert path from this start pose: nothing to learn

    def act(self, obs, env) -> np.ndarray:
        expert = self.tracker.act(obs, env)
        self.obs.append(obs)
        self.acts.append(np.clip(expert, -1, 1))
        chosen = expert if self.driver is None else self.driver(obs)
        return np.clip(chosen + self.rng.normal(0.0, self.sigma, 2), -1, 1)


def collect(make_env, episodes: int, noise: float, seed: int, margin: float = 1.0, max_steps: int = 5000,
            driver=None, replan: float | None = None):
    """(observations (N, obs), expert actions (N, 2)) from ``episodes`` rollouts.

    The tracker drives (``driver`` None) or ``driver(obs)`` does; noise of up to ``noise`` is added to the
    driven action; every state is labelled with the tracker's action (with ``replan``, the tracker plans
    again from wherever the robot has drifted to, see :class:`Tracker`).
    """
    rng = np.random.default_rng(seed)
    obs_list, act_list = [], []
    env = make_env()
    tracker = Tracker(margin=margin, replan=replan)  # a wider berth than the tracker's own leaves room for cloning errors
    for k in range(episodes):
        # noise only on some episodes' steps: the first episodes show the clean optimum
        sigma = noise * (k / max(episodes - 1, 1))
        try:
            rollout(env, _Labelled(tracker, driver, sigma, rng, obs_list, act_list), seed + k, max_steps=max_steps)
        except RuntimeError:
            pass  # an episode cut at max_steps keeps the states it labelled
    env.close()
    return np.asarray(obs_list, np.float32), np.asarray(act_list, np.float32)


def clone(model, make_env, episodes: int, noise: float, seed: int, margin: float = 1.0, epochs: int = 300,
          log_std: float = -1.6, dagger_rounds: int = 0, dagger_episodes: int | None = None, dagger_epochs: int | None = None,
          replan: float | None = None, log=print) -> float:
    """Behaviour cloning of the tracker, then ``dagger_rounds`` DAgger rounds; returns the final MSE."""
    obs, acts = collect(make_env, episodes, noise, seed, margin, replan=replan)
    mse = pretrain(model, obs, acts, epochs, log_std=log_std, seed=seed)
    log(f"behaviour cloning of the tracker: {len(obs)} states, action MSE {mse:.4f}")

    def driver(o):
        return model.predict(o, deterministic=True)[0]

    for r in range(dagger_rounds):
        more_obs, more_acts = collect(make_env, dagger_episodes or episodes, noise / 2, seed + 100_000 * (r + 1), margin,
                                      driver=driver, replan=replan)
        obs, acts = np.concatenate([obs, more_obs]), np.concatenate([acts, more_acts])
        mse = pretrain(model, obs, acts, dagger_epochs or epochs, log_std=log_std, seed=seed + r + 1)
        log(f"DAgger round {r + 1}: {len(more_obs)} states driven by the policy, {len(obs)} in all, action MSE {mse:.4f}")
    return mse


def _actor(model):
    """(parameters to fit, differentiable deterministic action of a batch of observations) of an SB3 model."""
    policy = model.policy
    if hasattr(policy, "mlp_extractor"):  # PPO / A2C: the Gaussian's mean (actions are clipped after)

        def act(x):
            features = policy.extract_features(x, policy.pi_features_extractor)
            return policy.action_net(policy.mlp_extractor.forward_actor(features))

        return [p for n, p in policy.named_parameters() if "value" not in n and n != "log_std"], act
    actor = policy.actor  # SAC / TD3: the squashed deterministic action
    if hasattr(actor, "get_action_dist_params"):
        return list(actor.parameters()), lambda x: torch.tanh(actor.get_action_dist_params(x)[0])
    return list(actor.parameters()), actor


def pretrain(model, obs: np.ndarray, actions: np.ndarray, epochs: int = 30, batch_size: int = 256,
             lr: float = 1e-3, log_std: float = -1.6, seed: int = 0) -> float:
    """Fit the policy's deterministic action to ``actions``; a Gaussian policy's spread becomes exp(``log_std``).

    Returns the final mean-squared error.
    """
    params, act = _actor(model)
    gen = torch.Generator().manual_seed(seed)
    x = torch.as_tensor(obs)
    y = torch.as_tensor(actions)
    opt = torch.optim.Adam(params, lr=lr)
    loss = torch.tensor(0.0)
    for _ in range(epochs):
        perm = torch.randperm(len(x), generator=gen)
        for i in range(0, len(x), batch_size):
            idx = perm[i:i + batch_size]
            loss = torch.mean((act(x[idx]) - y[idx]) ** 2)
            opt.zero_grad()
            loss.backward()
            opt.step()
    if hasattr(model.policy, "log_std"):
        with torch.no_grad():
            model.policy.log_std.fill_(log_std)
    if hasattr(model, "actor_target"):  # TD3: the target actor starts from the cloned one
        model.actor_target.load_state_dict(model.actor.state_dict())
    return float(loss.detach())
