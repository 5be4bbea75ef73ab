"""Gymnasium's conventions, as batching libraries rely on them: one info schema (the same keys and types at
every step from reset on, no NaN), and a native vector env that renders and reports like the sync one."""

import math

import gymnasium as gym
import numpy as np
import pytest

import sweeper_env  # noqa: F401
from sweeper_env.env import SweeperEnv
from sweeper_env.env.core import info_keys
from sweeper_env.env.vector import SweeperVectorEnv


def shape_of(info: dict) -> dict:
    """Each key's type (and a point's shape), nested dicts by their own keys."""
    out = {}
    for key, value in info.items():
        if isinstance(value, dict):
            out[key] = shape_of(value)
        elif isinstance(value, np.ndarray):
            out[key] = ("array", value.shape, value.dtype.kind)
        else:
            out[key] = type(value).__name__
    return out


def no_nan(info: dict) -> bool:
    for value in info.values():
        if isinstance(value, dict):
            if not no_nan(value):
                return False
        elif isinstance(value, (float, np.ndarray)) and np.asarray(value).dtype.kind == "f" and np.isnan(value).any():
            return False
    return True


@pytest.mark.parametrize("obs_mode", ["flat", "goal"])
def test_one_info_schema_from_reset_to_the_end(obs_mode):
    env = SweeperEnv(task="random", speed_limiter=True, obs_mode=obs_mode)
    _, info = env.reset(seed=2)
    expected = list(info_keys()) + (["penalty"] if obs_mode == "goal" else [])
    assert list(info) == expected
    schema = shape_of(info)
    rng = np.random.default_rng(0)
    ends = set()
    for _ in range(400):
        _, _, term, trunc, info = env.step(rng.uniform(-1, 1, 2) * [0.4, 1.0] + [0.3, 0.0])
        assert shape_of(info) == schema and no_nan(info)
        if term or trunc:
            ends.add(info["cause"])
            assert info["cause"] in ("goal", "collision", "rollover", "out_of_bounds", "time_limit")
            _, info = env.reset()
            assert shape_of(info) == schema
        else:
            assert info["cause"] == "" and info["time_ratio"] == -1.0
    assert ends, "no episode ended"


def test_a_success_reports_its_yardstick_and_a_failure_the_sentinel():
    from agents.rollout import rollout
    from agents.tracker import Tracker

    env = SweeperEnv(task="O-A")
    info, _ = rollout(env, Tracker(), seed=0)
    assert info["is_success"] and 0.9 < info["time_ratio"] < 1.1 and info["optimal_time"] > 0
    env.reset(seed=0)
    while True:
        _, _, term, trunc, info = env.step(np.array([1.0, 1.0]))
        if term or trunc:
            break
    assert info["cause"] == "rollover" and info["optimal_time"] == -1.0 and info["time_ratio"] == -1.0


def test_the_vector_env_has_every_key_for_every_sub_env_at_every_step():
    venv = SweeperVectorEnv(3, task="random")
    _, info = venv.reset(seed=0)
    keys = set(info)
    rng = np.random.default_rng(1)
    ended = 0
    for _ in range(150):
        _, _, term, trunc, info = venv.step(rng.uniform(-1, 1, (3, 2)))
        assert set(info) == keys and no_nan(info)
        for key in info_keys():
            assert info[f"_{key}"].all(), key  # every sub-env has every key (is_success too)
        ended += int((term | trunc).sum())
    assert ended


def test_the_vector_env_renders_a_frame_per_sub_env_and_records_video(tmp_path):
    pytest.importorskip("pygame")
    venv = gym.make_vec("sweeper_env/SweeperOA-v0", num_envs=2, vectorization_mode="vector_entry_point",
                        render_mode="rgb_array")
    venv.reset(seed=0)
    frames = venv.render()
    assert len(frames) == 2 and frames[0].shape == (600, 600, 3) and frames[0].dtype == np.uint8
    recorded = gym.wrappers.vector.RecordVideo(venv, str(tmp_path), episode_trigger=lambda k: k == 0, video_length=5)
    recorded.reset(seed=0)
    for _ in range(6):
        recorded.step(np.zeros((2, 2)))
    recorded.close()
    assert list(tmp_path.glob("*.mp4"))


def test_autoreset_mode_reaches_the_native_vector_env_through_make_vec():
    from gymnasium.vector import AutoresetMode

    venv = gym.make_vec("sweeper_env/SweeperOA-v0", num_envs=2, vectorization_mode="vector_entry_point",
                        autoreset_mode=AutoresetMode.SAME_STEP)
    assert venv.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    with pytest.raises(gym.error.Error, match="only through kwargs"):  # Gymnasium's own rule for entry points
        gym.make_vec("sweeper_env/SweeperOA-v0", num_envs=2, vectorization_mode="vector_entry_point",
                     vector_kwargs={"autoreset_mode": AutoresetMode.SAME_STEP})


def test_the_sync_vector_env_pads_like_the_native_one():
    """Through Gymnasium's SyncVectorEnv the single env's infos batch into the native env's keys."""
    sync = gym.make_vec("sweeper_env/SweeperOA-v0", num_envs=2, vectorization_mode="sync")
    native = gym.make_vec("sweeper_env/SweeperOA-v0", num_envs=2, vectorization_mode="vector_entry_point")
    _, a = sync.reset(seed=0)
    _, b = native.reset(seed=0)
    assert set(a) == set(b)
    a = sync.step(np.zeros((2, 2)))[4]
    b = native.step(np.zeros((2, 2)))[4]
    assert set(a) == set(b)
    for key in ("elapsed_time", "speed", "cause", "time_ratio", "start"):
        assert a[key].dtype.kind == b[key].dtype.kind and a[key].shape == b[key].shape, key
    assert math.isclose(a["elapsed_time"][0], b["elapsed_time"][0])
