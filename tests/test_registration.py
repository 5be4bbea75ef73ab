"""The registered ids: trainable by id alone, their step limit agrees with the env's time limit, and a
truncation by Gymnasium's TimeLimit carries the same end-of-episode info as the env's own."""

import math

import gymnasium as gym
import numpy as np
import pytest

import sweeper_env  # noqa: F401
from sweeper_env.tasks import TASKS


@pytest.mark.parametrize("task", [t for t in TASKS.values() if not t.random], ids=lambda t: t.name)
def test_fixed_task_step_limit_is_the_envs_time_limit(task):
    env = gym.make(task.env_id)
    assert env.spec.max_episode_steps == task.max_episode_steps
    env.reset(seed=0)
    base = env.unwrapped
    assert base.speed_limiter and base.task.name == task.name
    assert math.ceil(base.episode.time_limit / base.dt - 1e-9) == task.max_episode_steps


def test_random_task_step_limit_bounds_every_episode():
    env = gym.make("sweeper_env/SweeperRandom-v0")
    for seed in range(100):
        env.reset(seed=seed)
        assert env.unwrapped.episode.time_limit <= env.spec.max_episode_steps * env.unwrapped.dt


def test_time_limit_truncation_carries_the_summary():
    # the registered TimeLimit and the env's own step limit end a standing robot's episode at one step
    env = gym.make("sweeper_env/SweeperOA-v0", start_heading=1.2)
    env.reset(seed=0)
    steps = 0
    while True:
        steps += 1
        _, _, term, trunc, info = env.step(np.array([-1.0, 0.0]))
        if term or trunc:
            break
    assert trunc and not term and steps == TASKS["O-A"].max_episode_steps
    assert info["cause"] == "time_limit" and info["is_success"] is False and info["path_time"] > 0
    # a foreign, tighter TimeLimit still finds is_success in every step's info
    env = gym.make("sweeper_env/SweeperOA-v0", start_heading=1.2, max_episode_steps=3)
    env.reset(seed=0)
    for _ in range(3):
        _, _, term, trunc, info = env.step(np.array([-0.9, 0.0]))
    assert trunc and info["is_success"] is False


def test_ids_make_vector_envs_with_their_limits():
    venv = gym.make_vec("sweeper_env/SweeperOB-v0", num_envs=2, vectorization_mode="vector_entry_point")
    assert venv.unwrapped.max_episode_steps == TASKS["O-B"].max_episode_steps
    assert venv.unwrapped.base.speed_limiter
