"""The goal-conditioned layout: Gymnasium-Robotics' keys, a reward compute_reward reproduces for any goal
batch, the vector env's the same, and SB3's HER trains on it."""

import numpy as np
import pytest

from sweeper_env.env import SweeperEnv
from sweeper_env.env.vector import SweeperVectorEnv


def test_keys_spaces_and_reward_recomputation():
    env = SweeperEnv(task="random", obs_mode="goal", speed_limiter=True)
    obs, _ = env.reset(seed=1)
    assert list(obs) == ["observation", "achieved_goal", "desired_goal"]
    assert env.observation_space["observation"].shape == (44 - 5,)  # every part but the goal's
    assert env.observation_space.contains(obs)
    rng = np.random.default_rng(0)
    for _ in range(200):
        desired_now = obs["desired_goal"]
        obs, reward, term, trunc, info = env.step(rng.uniform(-1, 1, 2))
        # HER's relabelling: the reward of (next achieved, desired at the step) is the env's reward
        assert reward == env.compute_reward(obs["achieved_goal"], desired_now, info)
        assert reward in (0.0, -env.dt) or (term and info["cause"] != "goal" and reward < -100)
        if term or trunc:
            obs, _ = env.reset()
    # vectorised over a batch, with per-pair infos
    a, d = rng.uniform(-1, 1, (7, 2)), rng.uniform(-1, 1, (7, 2))
    d[0] = a[0]
    r = env.compute_reward(a, d, [{"cost": 0.0, "penalty": 9.0}] * 6 + [{"cost": 1.0, "penalty": 9.0}])
    assert r.shape == (7,) and r[0] == 0.0 and r[6] == -env.dt - 9.0


def test_vector_env_goal_rewards_equal_the_single_envs():
    kw = dict(task="O-A-B-C-O", obs_mode="goal", start_heading=1.2)
    venv = SweeperVectorEnv(2, **kw)
    singles = [SweeperEnv(**kw) for _ in range(2)]
    venv.reset(seed=4)
    for i, e in enumerate(singles):
        e.reset(seed=4 + i)
    rng = np.random.default_rng(1)
    for _ in range(30):
        a = rng.uniform(-1, 1, (2, 2)) * [0.3, 1.0] - [0.5, 0.0]
        obs, rew, term, trunc, _ = venv.step(a)
        for i, e in enumerate(singles):
            o, r, te, tr, _ = e.step(a[i])
            assert r == pytest.approx(rew[i], abs=1e-12)
            assert np.allclose(o["observation"], obs["observation"][i], atol=1e-6)
            assert np.allclose(o["desired_goal"], obs["desired_goal"][i])
        if term.any() or trunc.any():
            break


def test_her_with_sac_runs_on_it():
    from stable_baselines3 import SAC, HerReplayBuffer

    env = SweeperEnv(task="random", obs_mode="goal", speed_limiter=True)
    model = SAC("MultiInputPolicy", env, replay_buffer_class=HerReplayBuffer,
                replay_buffer_kwargs={"n_sampled_goal": 4, "goal_selection_strategy": "future", "copy_info_dict": True},
                learning_starts=200, batch_size=64, device="cpu", seed=0)
    model.learn(400)
    assert model.num_timesteps == 400
