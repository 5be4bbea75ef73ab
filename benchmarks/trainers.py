"""Training throughput of the RL libraries on the ids, with and without one torch thread:
``python benchmarks/trainers.py [--steps 8192] [--only sb3,zoo,skrl,tianshou,torchrl]``.

Each library trains PPO on ``sweeper_env/SweeperOA-v0`` for ``--steps`` environment steps (a small MLP, the
library's own defaults otherwise) in a fresh subprocess, once with torch's default threads and once with one
(``torch.set_num_threads(1)``, the Zoo's ``--num-threads 1``), and the env steps per second of the whole
run are printed. On a small machine the default (one thread per core inside every tiny matrix product)
is several times slower: that is the figure behind every recipe's thread setting in docs/trainers.md.
Libraries that are not installed are skipped (the ``clients``, ``zoo`` and ``skrl`` extras).
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import subprocess
import sys
import tempfile
import time

ENV_ID = "sweeper_env/SweeperOA-v0"

SB3 = """
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env
import sweeper_env
env = make_vec_env("{env}", n_envs=4, seed=0)
PPO("MlpPolicy", env, n_steps=512, batch_size=256, seed=0, device="cpu").learn({steps})
"""

SKRL = """
import gymnasium as gym, numpy as np, torch
import sweeper_env
from skrl.agents.torch.ppo import PPO, PPO_CFG
from skrl.envs.wrappers.torch import wrap_env
from skrl.memories.torch import RandomMemory
from skrl.trainers.torch import SequentialTrainer
from skrl.utils.model_instantiators.torch import deterministic_model, gaussian_model

raw = gym.make_vec("{env}", num_envs=4, vectorization_mode="vector_entry_point")
env = wrap_env(raw, verbose=False)
net = [{{"name": "net", "input": "OBSERVATIONS", "layers": [64, 64], "activations": "tanh"}}]
spaces = dict(observation_space=env.observation_space, action_space=env.action_space, device=env.device)
models = {{"policy": gaussian_model(**spaces, network=net, output="ACTIONS"),
          "value": deterministic_model(**spaces, network=net, output="ONE")}}
probe = {{"observations": torch.as_tensor(np.stack([raw.single_observation_space.sample() for _ in range(8)]),
                                         dtype=torch.float32)}}
models["policy"].act(probe, role="policy")  # builds skrl's lazy layers
agent = PPO(models=models, memory=RandomMemory(memory_size=512, num_envs=env.num_envs, device=env.device),
            cfg=PPO_CFG(rollouts=512, mini_batches=8, learning_epochs=10), **spaces)
SequentialTrainer(env=env, agents=agent, cfg={{"timesteps": {steps} // 4, "headless": True,
                                              "disable_progressbar": True}}).train()
"""

TIANSHOU = """
from tianshou.highlevel.config import OnPolicyTrainingConfig
from tianshou.highlevel.env import EnvFactoryRegistered, VectorEnvType
from tianshou.highlevel.experiment import ExperimentConfig, PPOExperimentBuilder
import sweeper_env
factory = EnvFactoryRegistered(task="{env}", venv_type=VectorEnvType.DUMMY)
PPOExperimentBuilder(factory, ExperimentConfig(seed=0, device="cpu", watch=False, persistence_enabled=False,
                                               log_file_enabled=False),
                     OnPolicyTrainingConfig(max_epochs=1, epoch_num_steps={steps}, num_training_envs=4,
                                            num_test_envs=1, test_step_num_episodes=1,
                                            collection_step_num_env_steps=512, batch_size=256)).build().run()
"""

TORCHRL = """
import torch
from tensordict.nn import NormalParamExtractor, TensorDictModule
from torchrl.collectors import SyncDataCollector
from torchrl.envs import GymEnv
from torchrl.modules import ProbabilisticActor, TanhNormal
from torchrl.objectives import ClipPPOLoss
from torchrl.objectives.value import GAE

if __name__ == "__main__":
    env = GymEnv("sweeper_env:{env}", num_envs=4)
    n = env.observation_spec["observation"].shape[-1]
    net = torch.nn.Sequential(torch.nn.Linear(n, 64), torch.nn.Tanh(), torch.nn.Linear(64, 4), NormalParamExtractor())
    actor = ProbabilisticActor(TensorDictModule(net, ["observation"], ["loc", "scale"]), in_keys=["loc", "scale"],
                               spec=env.action_spec, distribution_class=TanhNormal, return_log_prob=True)
    critic = TensorDictModule(torch.nn.Sequential(torch.nn.Linear(n, 64), torch.nn.Tanh(), torch.nn.Linear(64, 1)),
                              ["observation"], ["state_value"])
    loss = ClipPPOLoss(actor, critic)
    gae = GAE(gamma=0.99, lmbda=0.95, value_network=critic)
    opt = torch.optim.Adam(loss.parameters(), lr=3e-4)
    collector = SyncDataCollector(env, actor, frames_per_batch=2048, total_frames={steps})
    for batch in collector:
        with torch.no_grad():
            gae(batch)
        flat = batch.reshape(-1)
        for _ in range(10):
            for idx in torch.randperm(len(flat)).split(256):
                out = loss(flat[idx])
                total = out["loss_objective"] + out["loss_critic"] + out["loss_entropy"]
                opt.zero_grad(); total.backward(); opt.step()
    collector.shutdown(); env.close()
"""

LIBRARIES = {"sb3": ("stable_baselines3", SB3), "skrl": ("skrl", SKRL), "tianshou": ("tianshou", TIANSHOU),
             "torchrl": ("torchrl", TORCHRL), "zoo": ("rl_zoo3", None)}


def run(name: str, steps: int, one_thread: bool) -> float:
    """Env steps per second of a fresh process training ``name`` for ``steps`` steps."""
    module, script = LIBRARIES[name]
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    with tempfile.TemporaryDirectory() as tmp:
        if script is None:  # the Zoo, through its own command line
            cmd = [sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo", "--env", ENV_ID, "--gym-packages",
                   "sweeper_env", "-n", str(steps), "-f", tmp, "--eval-freq", "-1", "--seed", "0",
                   "--hyperparams", "n_envs:4", "n_steps:512", "batch_size:256"]
            cmd += ["--num-threads", "1"] if one_thread else []
        else:
            head = "import torch\ntorch.set_num_threads(1)\n" if one_thread else ""
            cmd = [sys.executable, "-c", head + script.format(env=ENV_ID, steps=steps)]
        t = time.perf_counter()
        done = subprocess.run(cmd, cwd=tmp, env=env, capture_output=True, text=True, timeout=3600)
        wall = time.perf_counter() - t
    if done.returncode != 0:
        raise RuntimeError(f"{name} failed:\n{done.stderr[-2000:]}")
    return steps / wall


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=8192)
    ap.add_argument("--only", default=",".join(LIBRARIES), help="comma-separated: " + ",".join(LIBRARIES))
    ap.add_argument("--json", help="write the figures here")
    args = ap.parse_args(argv)
    names = [n for n in args.only.split(",") if n]
    unknown = set(names) - set(LIBRARIES)
    if unknown:
        ap.error(f"unknown libraries {sorted(unknown)}; choose from {list(LIBRARIES)}")
    rows = {}
    print(f"PPO on {ENV_ID}, {args.steps} env steps per run, {os.cpu_count()} CPUs; env steps/s of the whole run")
    print(f"{'library':<10} {'default threads':>16} {'one thread':>11} {'speed-up':>9}")
    for name in names:
        if importlib.util.find_spec(LIBRARIES[name][0]) is None:
            print(f"{name:<10} {'not installed':>16}")
            continue
        default, one = run(name, args.steps, False), run(name, args.steps, True)
        rows[name] = {"default_threads": default, "one_thread": one}
        print(f"{name:<10} {default:>16.0f} {one:>11.0f} {one / default:>8.1f}x", flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"steps": args.steps, "cpus": os.cpu_count(), "rows": rows}, f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
