"""Warm-start PPO by behaviour cloning the tracker (DAgger-style: noisy rollouts, clean expert labels).

The tracker drives with Gaussian noise on its actions so the data covers states off the optimal path; every
visited state is labelled with the tracker's own (noise-free) action. The PPO policy's mean action is then
fitted to those labels by mean-squared error before reinforcement learning starts.
"""

from __future__ import annotations

import numpy as np
import torch

from agents.tracker import Tracker


def collect(make_env, episodes: int, noise: float, seed: int, margin: float = 1.0, max_steps: int = 5000):
    """(observations (N, obs), expert actions (N, 2)) from ``episodes`` noisy tracker rollouts."""
    rng = np.random.default_rng(seed)
    obs_list, act_list = [], []
    env = make_env()
    tracker = Tracker(margin=margin)  # a wider berth than the tracker's own leaves room for cloning errors
    for k in range(episodes):
        obs, _ = env.reset(seed=seed + k)
        tracker.reset(env)
        for _ in range(max_steps):
            expert = tracker(env)
            obs_list.append(obs)
            act_list.append(np.clip(expert, -1, 1))
            # noise only on some episodes' steps: the first episodes show the clean optimum
            sigma = noise * (k / max(episodes - 1, 1))
            action = np.clip(expert + rng.normal(0.0, sigma, 2), -1, 1)
            obs, _, term, trunc, _ = env.step(action)
            if term or trunc:
                break
    env.close()
    return np.asarray(obs_list, np.float32), np.asarray(act_list, np.float32)


def pretrain(model, obs: np.ndarray, actions: np.ndarray, epochs: int = 30, batch_size: int = 256,
             lr: float = 1e-3, log_std: float = -1.6, seed: int = 0) -> float:
    """Fit the policy's mean action to ``actions``; sets the exploration spread to exp(``log_std``).

    Returns the final mean-squared error.
    """
    policy = model.policy
    gen = torch.Generator().manual_seed(seed)
    x = torch.as_tensor(obs)
    y = torch.as_tensor(actions)
    params = [p for n, p in policy.named_parameters() if "value" not in n and n != "log_std"]
    opt = torch.optim.Adam(params, lr=lr)
    loss = torch.tensor(0.0)
    for _ in range(epochs):
        perm = torch.randperm(len(x), generator=gen)
        for i in range(0, len(x), batch_size):
            idx = perm[i:i + batch_size]
            features = policy.extract_features(x[idx], policy.pi_features_extractor)
            latent_pi = policy.mlp_extractor.forward_actor(features)
            mean = policy.action_net(latent_pi)
            loss = torch.mean((mean - y[idx]) ** 2)
            opt.zero_grad()
            loss.backward()
            opt.step()
    with torch.no_grad():
        policy.log_std.fill_(log_std)
    return float(loss.detach())
