"""Third-party trainers on the registered ids: RL Baselines3 Zoo (train, enjoy, and agents.evaluate reading
the Zoo run's settings) and skrl's PPO on the single and the native vector env."""

import subprocess
import sys
from collections import OrderedDict
from pathlib import Path

import numpy as np
import pytest
import yaml

from agents.evaluate import run_config

REPO = Path(__file__).resolve().parent.parent
ENV_ID = "sweeper_env/SweeperOA-v0"


def run(*cmd: str, cwd=REPO) -> subprocess.CompletedProcess:
    done = subprocess.run([sys.executable, *cmd], cwd=cwd, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, f"{' '.join(cmd)}\n{done.stdout[-2000:]}\n{done.stderr[-3000:]}"
    return done


def test_zoo_train_enjoy_and_evaluate(tmp_path):
    pytest.importorskip("rl_zoo3", reason="RL Baselines3 Zoo is the optional 'zoo' extra: pip install -e '.[zoo]'")
    run("-m", "rl_zoo3.train", "--algo", "ppo", "--env", ENV_ID, "--gym-packages", "sweeper_env",
        "--conf-file", "agents/hyperparams/ppo.yml", "-n", "512", "-f", str(tmp_path), "--seed", "0",
        "--eval-freq", "-1", "--hyperparams", "n_envs:2", "n_steps:256", "batch_size:128",
        "--env-kwargs", "shaping:0.5")
    folder = tmp_path / "ppo" / "sweeper_env-SweeperOA-v0_1"
    model = folder / "sweeper_env-SweeperOA-v0.zip"
    assert model.exists()
    enjoyed = run("-m", "rl_zoo3.enjoy", "--algo", "ppo", "--env", ENV_ID, "--gym-packages", "sweeper_env",
                  "-f", str(tmp_path), "--no-render", "-n", "300")
    assert "Episode Length" in enjoyed.stdout or "Mean episode length" in enjoyed.stdout
    # agents.evaluate reads the Zoo's args.yml: the registered options plus the run's --env-kwargs
    stored = run_config(model)
    assert stored["env_id"] == ENV_ID
    assert stored["env_kwargs"]["shaping"] == 0.5 and stored["env_kwargs"]["speed_limiter"] is True
    evaluated = run("-m", "agents.evaluate", "--agent", "ppo", "--model", str(model), "--episodes", "1",
                    "--json", str(tmp_path / "eval.json"))
    assert "O-A" in evaluated.stdout


def test_zoo_settings_are_read_without_running_python_tags(tmp_path):
    """The Zoo writes OrderedDict tags; they load as data, and other Python tags are refused."""
    zoo = tmp_path / "run"
    (zoo / "sweeper_env-SweeperOB-v0").mkdir(parents=True)
    args = OrderedDict([("algo", "ppo"), ("env", "sweeper_env/SweeperOB-v0"),
                        ("env_kwargs", {"penalty": 40.0}), ("seed", 7)])
    (zoo / "sweeper_env-SweeperOB-v0" / "args.yml").write_text(yaml.dump(args))
    assert "OrderedDict" in (zoo / "sweeper_env-SweeperOB-v0" / "args.yml").read_text()
    stored = run_config(zoo / "sweeper_env-SweeperOB-v0.zip")
    assert stored["env_kwargs"]["task"] == "O-B" and stored["env_kwargs"]["penalty"] == 40.0
    assert stored["seed"] == 7
    (zoo / "sweeper_env-SweeperOB-v0" / "args.yml").write_text("!!python/object/apply:os.system ['true']\n")
    with pytest.raises(ValueError, match="args.yml"):
        run_config(zoo / "sweeper_env-SweeperOB-v0.zip")


@pytest.mark.parametrize("vector", [False, True], ids=["single", "vector"])
def test_skrl_ppo_trains_on_the_registered_id(vector):
    pytest.importorskip("skrl", reason="skrl is optional: pip install -e '.[skrl]'")
    import gymnasium as gym
    import torch
    from skrl.agents.torch.ppo import PPO, PPO_CFG
    from skrl.envs.wrappers.torch import wrap_env
    from skrl.memories.torch import RandomMemory
    from skrl.trainers.torch import SequentialTrainer
    from skrl.utils.model_instantiators.torch import deterministic_model, gaussian_model

    import sweeper_env  # noqa: F401

    torch.manual_seed(0)
    raw = (gym.make_vec(ENV_ID, num_envs=4, vectorization_mode="vector_entry_point") if vector
           else gym.make(ENV_ID))
    env = wrap_env(raw, verbose=False)
    assert env.num_envs == (4 if vector else 1)
    net = [{"name": "net", "input": "OBSERVATIONS", "layers": [32, 32], "activations": "elu"}]
    spaces = dict(observation_space=env.observation_space, action_space=env.action_space, device=env.device)
    models = {"policy": gaussian_model(**spaces, network=net, output="ACTIONS"),
              "value": deterministic_model(**spaces, network=net, output="ONE")}
    probe = {"observations": torch.as_tensor(np.stack([raw.observation_space.sample() for _ in range(8)])
                                             .reshape(8, -1), dtype=torch.float32)}
    models["policy"].act(probe, role="policy")  # a forward pass builds skrl's lazy layers
    before = [p.detach().clone() for p in models["policy"].parameters()]
    agent = PPO(models=models, memory=RandomMemory(memory_size=64, num_envs=env.num_envs, device=env.device),
                cfg=PPO_CFG(rollouts=64, mini_batches=2, learning_epochs=2), **spaces)
    SequentialTrainer(env=env, agents=agent, cfg={"timesteps": 256, "headless": True, "disable_progressbar": True,
                                                   "close_environment_at_exit": False}).train()
    env.close()
    after = list(models["policy"].parameters())
    assert any(not torch.equal(a, b) for a, b in zip(before, after))  # PPO updated the policy
    assert all(np.isfinite(p.detach().numpy()).all() for p in after)
