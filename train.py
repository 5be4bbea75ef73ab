"""Train an agent on a sweeper-env task, then evaluate it beside the tracker and the planner's optimum.

    python train.py                                   # PPO on O-A, hyper-parameters from agents/hyperparams/ppo.yml
    python train.py --algo sac --task O-B --timesteps 500000 --seed 1 --out runs/O-B-sac-1
    python train.py --hyperparams learning_rate:3e-4 n_envs:4 --env-kwargs shaping:0.5
    python train.py --out runs/O-B-1 --resume         # continue a killed run from its last checkpoint

Hyper-parameters are read in RL Baselines3 Zoo's format (one section per registered environment id, in
``agents/hyperparams/ALGO.yml``); train.py's own settings (the behaviour-cloning warm start) come from
``agents/train.yml``. A run directory holds the model (model.zip, best_model.zip), the reward
normalisation (vecnormalize.pkl), checkpoints, TensorBoard logs (tb/), the periodic evaluations (eval/),
evaluation.json and the plots.
"""

from __future__ import annotations

import argparse
import ast
import json
import os
import re
import sys
import time
from pathlib import Path

import yaml

from agents.base import SB3_ALGORITHMS
from sweeper_env.tasks import TASKS, get_task

AGENTS_DIR = Path(__file__).parent / "agents"
#: Keys of a Zoo section that are not arguments of the algorithm's constructor.
ZOO_KEYS = ("n_timesteps", "n_envs", "policy", "normalize", "noise_type", "noise_std")


def _literal(text: str):
    try:
        return ast.literal_eval(text)
    except (ValueError, SyntaxError):
        return text  # a bare word is a string, as in the Zoo


class StoreDict(argparse.Action):
    """``key:value`` pairs into a dict (values read as Python literals), like the RL Zoo's flags."""

    def __call__(self, parser, namespace, values, option_string=None):
        out = {}
        for item in values:
            key, sep, value = item.partition(":")
            if not sep or not key:
                parser.error(f"{option_string} takes key:value pairs, got {item!r}")
            out[key] = _literal(value)
        setattr(namespace, self.dest, out)


def load_hyperparams(env_id: str, file: Path) -> dict:
    """The Zoo section of ``env_id`` in ``file``, with ``policy_kwargs`` evaluated as the Zoo does."""
    data = yaml.safe_load(file.read_text()) or {}
    if env_id not in data:
        raise SystemExit(f"error: {file} has no section {env_id!r}; it has {sorted(data)}")
    params = dict(data[env_id])
    if isinstance(params.get("policy_kwargs"), str):
        params["policy_kwargs"] = eval(params["policy_kwargs"], {"dict": dict})  # the RL Zoo's convention
    if isinstance(params.get("normalize"), str):
        params["normalize"] = eval(params["normalize"], {"dict": dict})
    return params


def train_settings(env_id: str, file: Path = AGENTS_DIR / "train.yml") -> dict:
    data = yaml.safe_load(file.read_text()) or {}
    return dict(data.get(env_id, {}))


def curve_episodes(task, env_kwargs: dict) -> dict:
    """The fixed episodes of the learning curve: a suite of drawn queries for the random task (not the
    test suite), else the default start and four seeded random start headings."""
    if task.random:
        from agents.suites import SUITES, load

        return {"queries": load(SUITES / "random-train-30.json")}
    from sweeper_env.env import SweeperEnv

    drawer = SweeperEnv(**{**env_kwargs, "start_heading": "random"})
    return {"queries": [{}] + [{"heading": drawer.draw_episode(seed=10_000 + k)[1]} for k in range(4)]}


def latest_checkpoint(folder: Path) -> tuple[Path, Path | None, int] | None:
    found = []
    for f in folder.glob("rl_model_*_steps.zip"):
        m = re.fullmatch(r"rl_model_(\d+)_steps\.zip", f.name)
        if m:
            found.append((int(m.group(1)), f))
    if not found:
        return None
    steps, model = max(found)
    norm = folder / f"rl_model_vecnormalize_{steps}_steps.pkl"
    return model, norm if norm.exists() else None, steps


def parse_args(argv=None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--algo", default="ppo", choices=list(SB3_ALGORITHMS))
    ap.add_argument("--task", default="O-A", choices=list(TASKS))
    ap.add_argument("--timesteps", type=int, help="total environment steps (default: the Zoo file's n_timesteps)")
    ap.add_argument("--n-envs", type=int, help="parallel environments (default: the Zoo file's n_envs)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", help="run directory (default: runs/TASK-ALGO-seedSEED, numbered on if taken)")
    ap.add_argument("--resume", action="store_true", help="continue from the run directory's last checkpoint")
    ap.add_argument("--conf-file", type=Path, help="Zoo-format hyper-parameters (default: agents/hyperparams/ALGO.yml)")
    ap.add_argument("--hyperparams", nargs="+", action=StoreDict, default={}, metavar="KEY:VALUE",
                    help="override hyper-parameters, e.g. learning_rate:3e-4 n_envs:4")
    ap.add_argument("--env-kwargs", nargs="+", action=StoreDict, default={}, metavar="KEY:VALUE",
                    help="override the registered id's env options, e.g. shaping:0.5")
    ap.add_argument("--eval-episodes", type=int, default=50, help="episodes of the final evaluation")
    ap.add_argument("--eval-freq", type=int, default=20000, help="steps between periodic evaluations")
    ap.add_argument("--checkpoint-freq", type=int, default=20000, help="steps between checkpoints")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    ap.add_argument("--no-tracker", action="store_true", help="leave the tracker out of the final table")
    ap.add_argument("--no-imitation", action="store_true", help="skip the behaviour-cloning warm start")
    return ap.parse_args(argv)


def main(argv=None) -> int:
    args = parse_args(argv)
    import gymnasium as gym
    import torch
    from stable_baselines3.common.callbacks import CheckpointCallback
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.noise import NormalActionNoise
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    import numpy as np

    import sweeper_env  # noqa: F401  (registers the environments)
    from agents import evaluate as ev
    from agents.base import sb3_class
    from agents.callbacks import QueryEvalCallback
    from agents.plots import learning_curve

    torch.set_num_threads(1)  # small MLPs train faster on one thread here
    task = get_task(args.task)
    env_id = task.env_id
    params = {**load_hyperparams(env_id, args.conf_file or AGENTS_DIR / "hyperparams" / f"{args.algo}.yml"),
              **args.hyperparams}
    total = int(args.timesteps or params.get("n_timesteps"))
    n_envs = int(args.n_envs or params.get("n_envs", 1))
    normalize = params.get("normalize", False)
    policy = params.get("policy", "MlpPolicy")
    noise_type, noise_std = params.get("noise_type"), float(params.get("noise_std", 0.1))
    algo_kwargs = {k: v for k, v in params.items() if k not in ZOO_KEYS}
    env_kwargs = {**gym.spec(env_id).kwargs, **args.env_kwargs}
    imitation = train_settings(env_id).get("imitation", {}) or {}
    out = Path(args.out or f"runs/{args.task}-{args.algo}-seed{args.seed}")
    if args.out is None and not args.resume:
        # like the RL Zoo: a default run folder that is taken gets the next free number
        k = 2
        while (out / "config.json").exists():
            out = Path(f"runs/{args.task}-{args.algo}-seed{args.seed}-{k}")
            k += 1
    ckpt_dir = out / "checkpoints"
    if args.resume:
        found = latest_checkpoint(ckpt_dir)
        if found is None:
            print(f"error: --resume but no checkpoint in {ckpt_dir}", file=sys.stderr)
            return 2
    elif (out / "model.zip").exists() or latest_checkpoint(ckpt_dir) is not None:
        print(f"error: {out} already holds a run; use --resume to continue it or --out for a new one", file=sys.stderr)
        return 2
    out.mkdir(parents=True, exist_ok=True)
    (out / "config.json").write_text(json.dumps({
        "task": args.task, "algo": args.algo, "env_id": env_id, "seed": args.seed, "timesteps": total,
        "n_envs": n_envs, "env_kwargs": env_kwargs, "hyperparams": {k: repr(v) for k, v in params.items()},
    }, indent=1))

    algo = sb3_class(args.algo)
    if n_envs > 1:  # the native vector env: every sub-env's step in one batched numpy pass
        from gymnasium.vector import AutoresetMode
        from stable_baselines3.common.vec_env import VecMonitor

        from agents.vec_env import GymnasiumVecEnv

        venv = VecMonitor(GymnasiumVecEnv(gym.make_vec(env_id, num_envs=n_envs, vectorization_mode="vector_entry_point",
                                                       autoreset_mode=AutoresetMode.SAME_STEP, **args.env_kwargs)))
        venv.seed(args.seed)
    else:
        venv = make_vec_env(env_id, n_envs=1, seed=args.seed, env_kwargs=args.env_kwargs, vec_env_cls=DummyVecEnv)
    gamma = algo_kwargs.get("gamma", 0.99)
    if args.resume:
        model_file, norm_file, steps = found
        venv = VecNormalize.load(str(norm_file), venv) if norm_file else venv
        model = algo.load(str(model_file), env=venv, device="cpu", tensorboard_log=str(out / "tb"))
        print(f"resuming {out} from step {model.num_timesteps}")
    else:
        if normalize:
            venv = VecNormalize(venv, gamma=gamma, **(normalize if isinstance(normalize, dict) else {}))
        if noise_type == "normal":
            algo_kwargs["action_noise"] = NormalActionNoise(np.zeros(2), noise_std * np.ones(2))
        model = algo(policy, venv, seed=args.seed, device="cpu", tensorboard_log=str(out / "tb"), verbose=0, **algo_kwargs)
        if imitation.get("episodes", 0) > 0 and not args.no_imitation:
            from agents.imitation import clone

            clone(model, lambda: gym.make(env_id, **args.env_kwargs), seed=args.seed, **imitation)
    callbacks = [
        CheckpointCallback(save_freq=max(args.checkpoint_freq // n_envs, 1), save_path=str(ckpt_dir),
                           save_vecnormalize=True),
        QueryEvalCallback(lambda: gym.make(env_id, **args.env_kwargs), args.eval_freq, out, args.algo, args.task,
                          **curve_episodes(task, env_kwargs)),
    ]
    remaining = total - model.num_timesteps
    start = time.perf_counter()
    if remaining > 0:
        model.learn(total_timesteps=remaining, callback=callbacks, progress_bar=not args.no_progress,
                    reset_num_timesteps=not args.resume, tb_log_name=args.algo)
    wall = time.perf_counter() - start
    model.save(str(out / "model.zip"))
    if isinstance(model.get_env(), VecNormalize):
        model.get_env().save(str(out / "vecnormalize.pkl"))
    best = out / "best_model.zip"
    chosen = best if best.exists() else out / "model.zip"

    rows, runs = [], {}
    eval_kwargs = {k: v for k, v in env_kwargs.items() if k != "task"}
    task_name = args.task if not task.random else "random"
    summary, trajs, optimum_info = ev.evaluate(args.algo, task_name, args.eval_episodes, chosen, "default", args.seed,
                                               eval_kwargs)
    rows.append(summary)
    runs[args.algo] = trajs
    if not args.no_tracker:
        tsum, ttrajs, _ = ev.evaluate("tracker", task_name, 1, None, "default", args.seed, eval_kwargs)
        rows.append(tsum)
        runs["tracker"] = ttrajs
    result = {"task": args.task, "algo": args.algo, "seed": args.seed, "timesteps": int(model.num_timesteps),
              "wall_time_s": wall, "model": str(chosen), "evaluations": rows}
    (out / "evaluation.json").write_text(json.dumps(result, indent=1))
    ev.plot_trajectories(out / "trajectories.png", optimum_info, runs, f"{args.task}: {args.algo} vs tracker vs optimum")
    learning_curve(out, out / "learning_curve.png")
    trained = model.num_timesteps - (steps if args.resume else 0)
    print(f"\n{args.task}: {model.num_timesteps} steps in {wall:.0f} s (this session: {trained / max(wall, 1e-9):.0f} steps/s "
          f"with {n_envs} envs); run directory {out}")
    print(f"planner optimum: time {summary['optimal_time_mean']:.2f} s, length {summary['optimal_length_mean']:.2f}")
    print(ev.format_rows(rows))
    return 0


if __name__ == "__main__":
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    raise SystemExit(main())
