"""The registered ids: trainable by id alone, and every episode truncates at its own time limit, with its
summary, whatever the options that bend it (control period, time-limit factor, the start)."""

import math

import gymnasium as gym
import numpy as np
import pytest

import sweeper_env  # noqa: F401
from agents.rollout import rollout
from agents.tracker import Tracker
from sweeper_env.tasks import TASKS


def stand_still(env) -> tuple[int, dict]:
    steps = 0
    while True:
        steps += 1
        _, _, term, trunc, info = env.step(np.array([-1.0, 0.0]))
        if term or trunc:
            assert trunc and not term
            return steps, info


@pytest.mark.parametrize("task", list(TASKS.values()), ids=lambda t: t.name)
def test_ids_carry_the_training_configuration_and_no_step_cap(task):
    env = gym.make(task.env_id)
    assert env.spec.max_episode_steps is None  # no outer TimeLimit that could come before the env's own
    env.reset(seed=0)
    base = env.unwrapped
    assert base.speed_limiter and base.task.name == task.name and base.route_hint == task.random


@pytest.mark.parametrize("kwargs", [{}, {"control_period": 0.1}, {"time_limit_factor": 10.0},
                                    {"control_period": 0.05, "time_limit_factor": 5.0}])
def test_an_episode_truncates_at_its_own_time_limit_with_its_summary(kwargs):
    env = gym.make("sweeper_env/SweeperOA-v0", start_heading=1.2, **kwargs)
    env.reset(seed=0)
    limit, dt = env.unwrapped.episode.time_limit, env.unwrapped.dt
    steps, info = stand_still(env)
    assert steps == math.ceil(limit / dt - 1e-9)
    assert info["cause"] == "time_limit" and info["is_success"] is False
    assert info["path_time"] == pytest.approx(steps * dt) and info["min_clearance"] > 10


def test_a_finer_control_period_still_reaches_the_goal():
    """At control_period 0.1 the tracker needs about 940 steps on O-A: the registered id used to cut it at 591."""
    env = gym.make("sweeper_env/SweeperOA-v0", control_period=0.1)
    info, trail = rollout(env, Tracker(), seed=0)
    assert info["cause"] == "goal" and len(trail) - 1 > 591


def test_random_task_episodes_of_any_period_end_by_their_own_limit():
    env = gym.make("sweeper_env/SweeperRandom-v0", control_period=0.05)
    env.reset(seed=3)
    steps, info = stand_still(env)
    assert steps == math.ceil(env.unwrapped.episode.time_limit / 0.05 - 1e-9) and steps > 2000
    assert info["cause"] == "time_limit"


def test_the_vector_env_truncates_by_each_episodes_own_limit():
    venv = gym.make_vec("sweeper_env/SweeperOB-v0", num_envs=2, vectorization_mode="vector_entry_point",
                        control_period=0.1, start_heading=1.0)
    venv.reset(seed=0)
    limits = [ep.time_limit for ep in venv.unwrapped.episodes]
    assert venv.unwrapped.config.speed_limiter
    steps = 0
    while True:
        steps += 1
        _, _, term, trunc, info = venv.step(np.array([[-1.0, 0.0], [-1.0, 0.0]]))
        if trunc.any():
            break
    assert trunc.all() and steps == math.ceil(limits[0] / 0.1 - 1e-9) and list(info["cause"]) == ["time_limit"] * 2


def test_an_outer_time_limit_still_finds_is_success_every_step():
    env = gym.make("sweeper_env/SweeperOA-v0", start_heading=1.2, max_episode_steps=3)
    env.reset(seed=0)
    for _ in range(3):
        _, _, term, trunc, info = env.step(np.array([-0.9, 0.0]))
    assert trunc and info["is_success"] is False
