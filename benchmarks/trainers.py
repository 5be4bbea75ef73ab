"""Training throughput of the RL libraries on the ids, with and without one torch thread:
``python benchmarks/trainers.py [--steps 8192] [--only sb3,zoo,skrl,tianshou,torchrl]``.

Each library trains PPO on ``sweeper_env/SweeperOA-v0`` for ``--steps`` environment steps (a small MLP, the
library's own defaults otherwise) in a fresh subprocess, once with torch's default threads and once with one
(``torch.set_num_threads(1)``, the Zoo's ``--num-threads 1``), and the env steps per second of the whole
run are printed. On a small machine the default (one thread per core inside every tiny matrix product)
is slower: that is the figure behind every recipe's thread setting in docs/trainers.md. The figures time
the training call only (imports and set-up aside), except the Zoo's, which is its whole command.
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
import time
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env
import sweeper_env
env = make_vec_env("{env}", n_envs=4, seed=0)
model = PPO("MlpPolicy", env, n_steps=512, batch_size=256, seed=0, device="cpu")
t = time.perf_counter()
model.learn({steps})
print("SPS", {steps} / (time.perf_counter() - t))
"""

SKRL = """
import time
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
trainer = SequentialTrainer(env=env, agents=agent, cfg={{"timesteps": {steps} // 4, "headless": True,
                                                        "disable_progressbar": True}})
t = time.perf_counter()
trainer.train()
print("SPS", {steps} / (time.perf_counter() - t))
"""

TIANSHOU = """
import time
from tianshou.highlevel.config import OnPolicyTrainingConfig
from tianshou.highlevel.env import EnvFactoryRegistered, VectorEnvType
from tianshou.highlevel.experiment import ExperimentConfig, PPOExperimentBuilder
import sweeper_env
factory = EnvFactoryRegistered(task="{env}", venv_type=VectorEnvType.DUMMY)
experiment = PPOExperimentBuilder(
    factory, ExperimentConfig(seed=0, device="cpu", watch=False, persistence_enabled=False, log_file_enabled=False),
    OnPolicyTrainingConfig(max_epochs=1, epoch_num_steps={steps}, num_training_envs=4, num_test_envs=1,
                           test_step_num_episodes=1, collection_step_num_env_steps=512, batch_size=256)).build()
t = time.perf_counter()
experiment.run()
print("SPS", {steps} / (time.perf_counter() - t))
"""

TORCHRL = """
import time
import torch
from tensordict.nn import NormalParamExtractor, TensorDictModule
try:
    from torchrl.collectors import Collector
except ImportError:  # TorchRL before 0.11
    from torchrl.collectors import SyncDataCollector as Collector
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
    collector = Collector(env, actor, frames_per_batch=2048, total_frames={steps})
    t = time.perf_counter()
    for batch in collector:
        with torch.no_grad():
            gae(batch)
        flat = batch.reshape(-1)
        for _ in range(10):
            for idx in torch.randperm(len(flat)).split(256):
                out = loss(flat[idx])
                total = out["loss_objective"] + out["loss_critic"] + out["loss_entropy"]
                opt.zero_grad(); total.backward(); opt.step()
    print("SPS", {steps} / (time.perf_counter() - t))
    collector.shutdown(); env.close()
"""

#: The loading process of --loaded: small dense linear algebra on numpy's default threads, forever.
LOADER = "import numpy as np\nrng = np.random.default_rng(0)\nwhile True:\n    np.linalg.svd(rng.random((300, 300)))\n"

LIBRARIES = {"sb3": ("stable_baselines3", SB3), "skrl": ("skrl", SKRL), "tianshou": ("tianshou", TIANSHOU),
             "torchrl": ("torchrl", TORCHRL), "zoo": ("rl_zoo3", None)}


def run(name: str, steps: int, one_thread: bool) -> float:
    """Env steps per second of ``name`` training for ``steps`` steps in a fresh process (the training only:
    imports and set-up left out; the Zoo's whole run, as it prints no timing of its own)."""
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
    said = [line.split()[1] for line in done.stdout.splitlines() if line.startswith("SPS ")]
    return float(said[-1]) if said else steps / wall


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=8192)
    ap.add_argument("--only", default=",".join(LIBRARIES), help="comma-separated: " + ",".join(LIBRARIES))
    ap.add_argument("--json", help="write the figures here")
    ap.add_argument("--loaded", action="store_true",
                    help="with a second process loading the machine (numpy's linear algebra on its default threads, "
                         "as a user's other work would), as training beside other runs does")
    args = ap.parse_args(argv)
    names = [n for n in args.only.split(",") if n]
    unknown = set(names) - set(LIBRARIES)
    if unknown:
        ap.error(f"unknown libraries {sorted(unknown)}; choose from {list(LIBRARIES)}")
    rows = {}
    loader = None
    if args.loaded:
        loader = subprocess.Popen([sys.executable, "-c", LOADER], stdout=subprocess.DEVNULL)
    print(f"PPO on {ENV_ID}, {args.steps} env steps per run, {os.cpu_count()} CPUs"
          f"{', a second process loading the machine' if args.loaded else ''}; env steps/s of training")
    print(f"{'library':<10} {'default threads':>16} {'one thread':>11} {'speed-up':>9}")
    for name in names:
        if importlib.util.find_spec(LIBRARIES[name][0]) is None:
            print(f"{name:<10} {'not installed':>16}")
            continue
        default, one = run(name, args.steps, False), run(name, args.steps, True)
        rows[name] = {"default_threads": default, "one_thread": one}
        print(f"{name:<10} {default:>16.0f} {one:>11.0f} {one / default:>8.1f}x", flush=True)
    if loader is not None:
        loader.kill()
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"steps": args.steps, "cpus": os.cpu_count(), "loaded": args.loaded, "rows": rows}, f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
