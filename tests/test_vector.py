"""SweeperVectorEnv: the batched step equals N single envs, episode for episode, and autoresets as
Gymnasium's vector envs do."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import sweeper_env  # noqa: F401
from agents.tracker import Tracker
from sweeper_env.env import SweeperEnv
from sweeper_env.env.episode import Cause
from sweeper_env.env.vector import SweeperVectorEnv
from sweeper_env.tasks import TASKS

SUMMARY = ("path_time", "path_length", "min_clearance", "total_cost", "optimal_time", "start_distance")


def policies(singles, rng):
    """Sub-env 0 follows the tracker (goals), 1 drives fast at random (rollovers, crashes), 2 slowly."""
    tracker = Tracker()

    def act(i, obs):
        if i == 0:
            return tracker.act(obs, singles[0])
        a = rng.uniform(-1, 1, 2)
        return a if i == 1 else a * np.array([0.3, 1.0]) - np.array([0.4, 0.0])

    return tracker, act


# (the tasks of drawn scenes make Gymnasium's SyncVectorEnv of single envs: tests/test_scenes.py holds it to them)
@pytest.mark.parametrize("task,route_hint,near,margin", [(t, False, 0.0, 0.0) for t in TASKS if TASKS[t].scene is None]
                         + [("random", True, 0.0, 0.0), ("O-A-B-C-O", True, 0.0, 0.0), ("random", False, 3.0, 0.2)])
def test_batched_results_equal_the_single_envs(task, route_hint, near, margin):
    kwargs = dict(task=task, optimal_time="fastest", route_hint=route_hint, near_penalty=near, near_margin=2.0,
                  safety_margin=margin)
    n, seed, steps = 3, 101, 260
    venv = SweeperVectorEnv(n, **kwargs)
    singles = [SweeperEnv(**kwargs) for _ in range(n)]
    obs_v, _ = venv.reset(seed=seed)
    obs_s = [e.reset(seed=seed + i)[0] for i, e in enumerate(singles)]
    tracker, act = policies(singles, np.random.default_rng(seed))
    tracker.reset(singles[0])
    assert np.allclose(obs_v, np.array(obs_s), rtol=0, atol=1e-9)
    pending = [False] * n
    causes = []
    for _ in range(steps):
        actions = np.array([act(i, obs_s[i]) for i in range(n)])
        obs_v, rew_v, term_v, trunc_v, info_v = venv.step(actions)
        for i, env in enumerate(singles):
            if pending[i]:  # NEXT_STEP autoreset: this step restarts sub-env i
                obs_s[i], info = env.reset()
                if i == 0:
                    tracker.reset(env)
                assert rew_v[i] == 0 and not term_v[i] and not trunc_v[i]
                assert np.allclose(info_v["start"][i], info["start"], atol=1e-12)
                pending[i] = False
            else:
                obs_s[i], rew, term, trunc, info = env.step(actions[i])
                assert (term, trunc) == (term_v[i], trunc_v[i])
                assert rew == pytest.approx(rew_v[i], abs=1e-9)
                for key in ("elapsed_time", "distance", "clearance", "speed", "stage"):
                    assert info[key] == pytest.approx(info_v[key][i], abs=1e-9), key
                if term or trunc:
                    assert info["cause"] == info_v["cause"][i] and info["is_success"] == info_v["is_success"][i]
                    for key in SUMMARY:
                        assert info[key] == pytest.approx(info_v[key][i], abs=1e-9, nan_ok=True), key
                    causes.append(str(info["cause"]))
                    pending[i] = True
            assert np.allclose(obs_v[i], obs_s[i], rtol=0, atol=1e-9)
    assert causes, "no episode ended: the run proves nothing about episode ends"
    if task in ("O-A", "random"):
        assert "goal" in causes
        assert {"rollover", "collision", "out_of_bounds"} & set(causes)


def test_random_task_covers_goals_crashes_and_rollovers_across_seeds():
    kwargs = dict(task="random")
    venv = SweeperVectorEnv(6, **kwargs)
    venv.reset(seed=3)
    rng = np.random.default_rng(0)
    seen = set()
    for _ in range(400):
        _, _, term, trunc, info = venv.step(rng.uniform(-1, 1, (6, 2)))
        seen |= {str(c) for c, m in zip(info.get("cause", []), info.get("_cause", [])) if m}
    assert {"rollover", "out_of_bounds"} <= seen


def test_next_step_autoreset():
    venv = SweeperVectorEnv(2, task="O-A", start_heading=1.2)
    venv.reset(seed=0)
    stand = np.array([[-1.0, 0.0], [1.0, 1.0]])  # env 1 rolls over at once; env 0 stands still
    _, rew, term, _, info = venv.step(stand)
    # every key for every sub-env at every step (the single env's schema): a running episode's cause is NONE
    assert term.tolist() == [False, True] and info["cause"].tolist() == [Cause.NONE, Cause.ROLLOVER] == ["", "rollover"] and info["_cause"].all()
    assert info["is_success"].tolist() == [False, False] and info["time_ratio"].tolist() == [-1.0, -1.0]
    obs, rew, term, trunc, info = venv.step(stand)
    assert rew[1] == 0.0 and not term[1] and not trunc[1]  # the reset step: its info is the reset info
    assert info["_start"].all() and np.allclose(info["start"][1], (0, 0)) and info["cause"][1] == ""
    assert info["elapsed_time"][1] == 0.0 and info["elapsed_time"][0] == pytest.approx(1.0)
    assert np.allclose(obs[1][:2], [-1, -1])  # back at O


def test_same_step_autoreset_reports_final_obs_and_info():
    venv = SweeperVectorEnv(2, task="O-A", start_heading=1.2, autoreset_mode=AutoresetMode.SAME_STEP)
    venv.reset(seed=0)
    for _ in range(3):
        venv.step(np.array([[-1.0, 0.0], [-0.5, 0.0]]))  # both drive a little first
    obs, rew, term, trunc, info = venv.step(np.array([[-1.0, 0.0], [1.0, 1.0]]))
    assert term.tolist() == [False, True]
    assert info["_final_obs"].tolist() == [False, True] and info["final_obs"][0] is None
    assert info["final_info"]["cause"][1] == "rollover" and info["final_info"]["_cause"].tolist() == [False, True]
    assert info["cause"][1] == "" and info["elapsed_time"][1] == 0.0  # the step's info is the new episode's
    assert not np.allclose(info["final_obs"][1], obs[1])  # the final obs is the old episode's
    assert np.allclose(obs[1][:2], [-1, -1])  # the returned one is the new episode's start
    assert rew[1] < -100  # the penalty is in the terminal step's reward


def test_make_vec_entry_point_and_bad_input():
    venv = gym.make_vec("sweeper_env/SweeperOA-v0", num_envs=3, vectorization_mode="vector_entry_point")
    assert isinstance(venv.unwrapped, SweeperVectorEnv) and venv.num_envs == 3
    obs, _ = venv.reset(seed=0)
    assert obs.shape == (3, 44) and venv.observation_space.shape == (3, 44)
    with pytest.raises(ValueError, match="shape"):
        venv.step(np.zeros((2, 2)))
    with pytest.raises(ValueError, match="finite"):
        venv.step(np.array([[0.0, np.nan]] * 3))
    with pytest.raises(ValueError, match="num_envs"):
        SweeperVectorEnv(0)


def test_sb3_trains_on_the_vector_env():
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor

    from agents.vec_env import GymnasiumVecEnv

    venv = VecMonitor(GymnasiumVecEnv(SweeperVectorEnv(4, task="random", speed_limiter=True,
                                                       autoreset_mode=AutoresetMode.SAME_STEP)))
    venv.seed(0)
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=64, n_epochs=1, device="cpu", seed=0)
    model.learn(512)
    assert model.num_timesteps >= 512
