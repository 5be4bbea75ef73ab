"""Agents: the tracker reaches every goal legally; train.py writes a run and resumes it; evaluate's JSON."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from agents.rollout import rollout as run_episode
from agents.tracker import Tracker
from sweeper_env.env import SweeperEnv

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.parametrize("task", ["O-A", "O-B", "O-C", "O-A-B-C-O"])
def test_tracker_reaches_the_goal_legally(task):
    env = SweeperEnv(task=task)
    info, trail = run_episode(env, Tracker(), seed=0)
    assert info["is_success"] and info["cause"] == "goal"
    assert info["min_clearance"] >= 10.0 and info["total_cost"] == 0
    assert info["time_ratio"] <= 1.01


def run(*args, timeout=900):
    out = subprocess.run([sys.executable, *args], cwd=ROOT, capture_output=True, text=True, timeout=timeout)
    assert out.returncode == 0, out.stderr[-3000:]
    return out


def test_train_smoke_and_resume(tmp_path):
    common = ["train.py", "--task", "O-A", "--n-envs", "2", "--out", str(tmp_path / "run"), "--eval-episodes", "1",
              "--eval-freq", "1024", "--checkpoint-freq", "1024", "--no-progress", "--no-tracker"]
    cloned = run(*common, "--timesteps", "2048", "--imitation", "episodes:3", "dagger_rounds:1", "dagger_episodes:1")
    d = tmp_path / "run"
    # --imitation overrides agents/train.yml's settings, and the run records what it used
    assert json.loads((d / "config.json").read_text())["imitation"]["episodes"] == 3
    assert "DAgger round 1:" in cloned.stdout and "DAgger round 2" not in cloned.stdout
    for name in ("model.zip", "vecnormalize.pkl", "evaluation.json", "trajectories.png", "learning_curve.png", "config.json"):
        assert (d / name).exists(), name
    assert any((d / "tb").iterdir())
    first = json.loads((d / "evaluation.json").read_text())
    assert first["timesteps"] >= 2048
    assert set(first["evaluations"][0]) >= {"success_rate", "time_ratio_mean", "collisions"}
    # a second run in the same folder without --resume is refused, so nothing is overwritten
    refused = subprocess.run([sys.executable, *common, "--timesteps", "2048"], cwd=ROOT, capture_output=True, text=True)
    assert refused.returncode == 2 and "--resume" in refused.stderr
    out = run(*common, "--timesteps", "4096", "--resume")
    assert "resuming" in out.stdout and "from step 2048" in out.stdout
    second = json.loads((d / "evaluation.json").read_text())
    assert second["timesteps"] >= 4096
    steps = sorted(int(p.name.split("_")[2]) for p in (d / "checkpoints").glob("rl_model_*_steps.zip"))
    assert steps[-1] >= 4096 and 2048 in steps
    # a checkpoint evaluates with its run's env options (the speed limiter, here) and its own step's statistics
    from agents.base import normalizer_file
    from agents.evaluate import run_env_kwargs

    ckpt = d / "checkpoints" / "rl_model_2048_steps.zip"
    assert run_env_kwargs(ckpt) == {k: v for k, v in json.loads((d / "config.json").read_text())["env_kwargs"].items()
                                    if k != "task"}
    assert run_env_kwargs(ckpt)["speed_limiter"] is True
    assert normalizer_file(ckpt) == d / "checkpoints" / "rl_model_vecnormalize_2048_steps.pkl"
    # wall times add up over sessions: the resumed curve goes on from the first session's clock, and the
    # evaluation counts both sessions' learning (and keeps the first session's imitation time)
    walls = [p["wall_s"] for p in json.loads((d / "eval" / "curve.json").read_text())]
    assert len(walls) >= 4 and walls == sorted(walls) and walls[-1] <= second["wall_time_s"]
    assert first["wall_time_s"] < second["wall_time_s"]
    assert first["imitation_wall_s"] > 0 and second["imitation_wall_s"] == first["imitation_wall_s"]
    assert json.loads((d / "config.json").read_text())["imitation"]["episodes"] == 3  # kept through the resume


def test_train_goes_on_from_a_trained_agent(tmp_path):
    import torch
    from stable_baselines3 import PPO

    common = ["train.py", "--task", "O-A", "--n-envs", "2", "--eval-episodes", "1", "--eval-freq", "1024",
              "--checkpoint-freq", "1024", "--no-progress", "--no-tracker", "--timesteps", "1024"]
    first, second = tmp_path / "first", tmp_path / "second"
    # policy_kwargs from the command line is read as the Zoo reads it: a dict(...) expression
    run(*common, "--no-imitation", "--hyperparams", "policy_kwargs:dict(net_arch=[16, 16])", "--out", str(first))
    trained = PPO.load(first / "model.zip", device="cpu").policy.state_dict()
    assert trained["mlp_extractor.policy_net.0.weight"].shape[0] == 16
    # learning rate 0 keeps the weights as they start: they are the trained model's, not a new seed's policy;
    # the net stays the model's own, and log_std_init resets the spread; the run trains under a stricter
    # rule (safety_margin) on random headings, with a 3-episode learning curve
    run(*common, "--seed", "1", "--hyperparams", "learning_rate:0.0", "policy_kwargs:dict(net_arch=[64, 64], log_std_init=-3.0)",
        "--trained-agent", str(first / "model.zip"), "--out", str(second),
        "--env-kwargs", "safety_margin:0.5", "start_heading:random", "--curve-episodes", "3")
    tuned = PPO.load(second / "model.zip", device="cpu").policy.state_dict()
    assert trained.keys() == tuned.keys()
    assert all(torch.equal(trained[k], tuned[k]) for k in trained if k != "log_std")
    assert torch.equal(tuned["log_std"], torch.full((2,), -3.0)) and not torch.equal(trained["log_std"], tuned["log_std"])
    # the reward statistics saved beside the trained model go on (the RL Zoo's rule): twice the samples
    import pickle

    counts = [pickle.loads((d / "vecnormalize.pkl").read_bytes()).ret_rms.count for d in (first, second)]
    assert counts[1] == pytest.approx(2 * counts[0], abs=1e-3)
    config = json.loads((second / "config.json").read_text())
    assert config["trained_agent"] == str(first / "model.zip") and config["imitation"] == {}
    # the training-only stricter rule is recorded, and evaluations of the run leave it out (the task's rule)
    from agents.evaluate import run_env_kwargs

    assert config["env_kwargs"]["safety_margin"] == 0.5
    assert "safety_margin" not in run_env_kwargs(second / "model.zip")
    assert run_env_kwargs(second / "model.zip")["start_heading"] == "random"
    assert {p["episodes"] for p in json.loads((second / "eval" / "curve.json").read_text())} == {3}
    # the new run counts its own steps: its evaluation is at 1024 (the trained model had 1024 already)
    assert json.loads((second / "evaluation.json").read_text())["timesteps"] == 1024
    # a model trained without the route hint goes on in an env with it: the hint's entries, appended to the
    # observation, start with zero weights, so the new run's policy acts as the model does on its own entries
    wide = tmp_path / "wide"
    run(*common, "--hyperparams", "learning_rate:0.0", "--trained-agent", str(first / "model.zip"), "--out", str(wide),
        "--env-kwargs", "route_hint:True")
    widened = PPO.load(wide / "model.zip", device="cpu")
    narrow = PPO.load(first / "model.zip", device="cpu")
    assert widened.observation_space.shape[0] == narrow.observation_space.shape[0] + 3
    env = SweeperEnv(task="random", route_hint=True, optimal_time="shortest")
    for seed in range(5):
        obs, _ = env.reset(seed=seed)
        assert np.allclose(widened.predict(obs, deterministic=True)[0],
                           narrow.predict(obs[:-3], deterministic=True)[0], rtol=0, atol=1e-6)  # float sums only
        assert np.allclose(widened.policy.predict_values(widened.policy.obs_to_tensor(obs)[0]).item(),
                           narrow.policy.predict_values(narrow.policy.obs_to_tensor(obs[:-3])[0]).item(), atol=1e-6)
    counts.append(pickle.loads((wide / "vecnormalize.pkl").read_bytes()).ret_rms.count)
    assert counts[2] == pytest.approx(2 * counts[0], abs=1e-3)  # the reward statistics go on here too
    # a model of other spaces (the generalist sees the route hint) is refused by name, leaving no run behind
    bad = subprocess.run([sys.executable, *common, "--trained-agent", str(ROOT / "agents/pretrained/random.zip"),
                          "--out", str(tmp_path / "bad")], cwd=ROOT, capture_output=True, text=True)
    assert bad.returncode == 2 and "--trained-agent" in bad.stderr and "spaces do not match" in bad.stderr
    assert not (tmp_path / "bad").exists()
    malformed = subprocess.run([sys.executable, *common, "--hyperparams", "policy_kwargs:dict(net_arch=[16",
                                "--out", str(tmp_path / "bad")], cwd=ROOT, capture_output=True, text=True)
    assert malformed.returncode == 2 and "--hyperparams: policy_kwargs" in malformed.stderr
    for extra in (["--resume", "--out", str(second)], ["--out", str(tmp_path / "none")]):
        refused = subprocess.run([sys.executable, *common, "--trained-agent", str(tmp_path / "missing.zip"), *extra],
                                 cwd=ROOT, capture_output=True, text=True)
        assert refused.returncode == 2 and "--trained-agent" in refused.stderr


def test_evaluate_cli_json(tmp_path):
    out_json = tmp_path / "e.json"
    run("-m", "agents.evaluate", "--agent", "tracker", "--task", "O-A", "--episodes", "2", "--json", str(out_json),
        "--plot", str(tmp_path / "e.png"))
    data = json.loads(out_json.read_text())
    keys = {"task", "agent", "episodes", "success_rate", "time_mean", "length_mean", "time_ratio_mean",
            "length_ratio_mean", "min_clearance", "collisions", "rollovers", "timeouts"}
    assert keys <= set(data) and data["episodes"] == 2 and data["agent"] == "tracker"
    assert (tmp_path / "e.png").stat().st_size > 10_000
    bad = subprocess.run([sys.executable, "-m", "agents.evaluate", "--agent", "ppo", "--task", "O-A"], cwd=ROOT,
                         capture_output=True, text=True)
    assert bad.returncode == 2 and "--model" in bad.stderr


def test_pretrained_models_evaluate_without_training(tmp_path):
    shipped = sorted((ROOT / "agents" / "pretrained").glob("*.zip"))
    assert shipped, "agents/pretrained/ ships no model"
    task = shipped[0].stem
    out_json = tmp_path / "p.json"
    run("-m", "agents.evaluate", "--agent", "ppo", "--task", task, "--pretrained", "--episodes", "1", "--json", str(out_json))
    data = json.loads(out_json.read_text())
    assert data["agent"] == "ppo" and data["episodes"] == 1 and 0.0 <= data["success_rate"] <= 1.0


def test_replanning_tracker_recovers_from_where_it_was_pushed():
    """With ``replan``, a robot pushed off the path gets a new fastest path from its own pose and heading
    (an expert for DAgger's off-path states) and still reaches the goal legally."""
    env = SweeperEnv(task="random", start_heading="random", speed_limiter=True)
    tracker = Tracker(replan=1.0)
    for seed in range(3):
        obs, _ = env.reset(seed=seed)
        first = tracker.reset(env)
        # a hard turn at half speed against the path's first turn: off the path, still legal this early
        turn = -np.sign(getattr(first.pieces[0], "sweep", -1.0))
        for _ in range(4):
            obs, _, term, trunc, info = env.step(np.array([0.0, turn]))
            assert not (term or trunc), info["cause"]
        x, y, h = env.pose
        obs, _, term, trunc, info = env.step(tracker.act(obs, env))
        assert tracker.path is not first
        assert np.allclose(tracker.path.start, (x, y), atol=1e-6)
        assert abs((tracker.path.start_heading - h + np.pi) % (2 * np.pi) - np.pi) < 1e-6
        while not (term or trunc):
            obs, _, term, trunc, info = env.step(tracker.act(obs, env))
        assert info["cause"] == "goal" and info["min_clearance"] >= 10.0
