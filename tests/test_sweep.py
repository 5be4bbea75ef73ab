"""Ray Tune sweeps (agents.sweep): trials are train.py runs, their results make the summary table, and a
failed trial is reported, not dropped."""

import argparse
import json
import subprocess
import sys
from pathlib import Path

import pytest

from agents.sweep import seed_list, task_list, train_command

REPO = Path(__file__).resolve().parent.parent
# Two rollouts of 2 envs x 512 steps, so that the run ends at exactly 2,048 steps (PPO stops on a rollout boundary).
SHORT = ["--timesteps", "2048", "--n-envs", "2", "--hyperparams", "n_steps:512", "--no-imitation",
         "--eval-episodes", "1", "--no-tracker", "--eval-freq", "100000", "--checkpoint-freq", "100000"]


def test_seed_and_task_lists():
    assert seed_list("0-4") == [0, 1, 2, 3, 4]
    assert seed_list("0-2,9,1") == [0, 1, 2, 9]
    for bad in ("3-1", "a", "-2", "1-b"):
        with pytest.raises(argparse.ArgumentTypeError):
            seed_list(bad)
    assert task_list("O-A, O-A-B-C-O") == ["O-A", "O-A-B-C-O"]
    with pytest.raises(argparse.ArgumentTypeError, match="O-Z"):
        task_list("O-A,O-Z")


def test_a_retried_trial_resumes_from_its_checkpoint(tmp_path):
    config = {"task": "O-B", "algo": "ppo", "seed": 3}
    cmd = train_command(config, tmp_path, ["--timesteps", "10"])
    assert cmd[1:3] == ["-m", "agents.training"] and "--resume" not in cmd
    assert cmd[cmd.index("--seed") + 1] == "3" and cmd[cmd.index("--out") + 1] == str(tmp_path)
    (tmp_path / "checkpoints").mkdir()
    (tmp_path / "checkpoints" / "rl_model_2048_steps.zip").write_bytes(b"")
    assert train_command(config, tmp_path, [])[-1] == "--resume"


def sweep(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "agents.sweep", *args], cwd=REPO, capture_output=True, text=True,
                          timeout=600)


def test_two_trial_sweep_on_local_ray(tmp_path):
    pytest.importorskip("ray.tune", reason="Ray Tune is the optional 'sweep' extra: pip install -e '.[sweep]'")
    done = sweep("--tasks", "O-A", "--seeds", "0-1", "--out", str(tmp_path), "--num-cpus", "2", "--", *SHORT)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    for seed in (0, 1):
        run = json.loads((tmp_path / f"O-A-ppo-seed{seed}" / "evaluation.json").read_text())
        assert run["seed"] == seed and run["timesteps"] == 2048
        assert (tmp_path / f"O-A-ppo-seed{seed}" / "model.zip").exists()
    assert "| O-A | ppo | 2 |" in done.stdout
    assert "2 of 2 trials done" in done.stderr


def test_a_failing_trial_is_reported_with_its_error(tmp_path):
    pytest.importorskip("ray.tune", reason="Ray Tune is the optional 'sweep' extra: pip install -e '.[sweep]'")
    done = sweep("--tasks", "O-A", "--seeds", "0", "--out", str(tmp_path), "--num-cpus", "1", "--retries", "1",
                 "--", "--hyperparams", "no_such_argument:1")
    assert done.returncode == 1
    assert "failed after 2 attempt(s): O-A ppo seed 0" in done.stderr
    assert "no_such_argument" in done.stderr  # train.py's own error comes through
    assert "0 of 1 trials done" in done.stderr
