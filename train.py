"""Train PPO on a sweeper-env task, then evaluate it beside the tracker and the planner's optimum.

    python train.py                                   # O-A with the hyper-parameters in agents/hyperparams.yml
    python train.py --task O-B --timesteps 500000 --seed 1 --out runs/O-B-1
    python train.py --out runs/O-B-1 --resume         # continue a killed run from its last checkpoint

A run directory holds the model (model.zip, best_model.zip), the reward normalisation (vecnormalize.pkl),
checkpoints, TensorBoard logs (tb/), the periodic evaluations (eval/), evaluation.json and the plots.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
import time
from pathlib import Path

import yaml

ENV_ID = "sweeper_env/Sweeper-v0"
HYPERPARAMS = Path(__file__).parent / "agents" / "hyperparams.yml"


def load_hyperparams(task: str, file: Path = HYPERPARAMS) -> dict:
    data = yaml.safe_load(file.read_text())
    if ENV_ID not in data:
        raise SystemExit(f"error: {file} has no section {ENV_ID!r}")
    section = data[ENV_ID]
    if task not in section:
        raise SystemExit(f"error: {file} has no hyper-parameters for task {task!r}; it has {sorted(section)}")
    params = dict(section[task])
    if isinstance(params.get("policy_kwargs"), str):
        params["policy_kwargs"] = eval(params["policy_kwargs"], {"dict": dict})  # the RL Zoo's convention
    return params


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
    ap.add_argument("--task", default="O-A", choices=["O-A", "O-B", "O-C", "O-A-B-C-O"])
    ap.add_argument("--timesteps", type=int, help="total environment steps (default: from the YAML file)")
    ap.add_argument("--n-envs", type=int, help="parallel environments (default: from the YAML file)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", help="run directory (default: runs/TASK-seedSEED, numbered on if taken)")
    ap.add_argument("--resume", action="store_true", help="continue from the run directory's last checkpoint")
    ap.add_argument("--hyperparams", type=Path, default=HYPERPARAMS)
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
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import CheckpointCallback, EvalCallback
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    import sweeper_env  # noqa: F401  (registers the environment)
    from agents import evaluate as ev
    from agents.plots import learning_curve

    torch.set_num_threads(1)  # small MLPs train faster on one thread here
    params = load_hyperparams(args.task, args.hyperparams)
    total = int(args.timesteps or params.pop("n_timesteps"))
    params.pop("n_timesteps", None)
    n_envs = int(args.n_envs or params.pop("n_envs"))
    params.pop("n_envs", None)
    env_kwargs = {"task": args.task, **params.pop("env_kwargs", {})}
    normalize_reward = params.pop("normalize_reward", True)
    imitation = params.pop("imitation", {}) or {}
    out = Path(args.out or f"runs/{args.task}-seed{args.seed}")
    if args.out is None and not args.resume:
        # like the RL Zoo: a default run folder that is taken gets the next free number
        k = 2
        while (out / "config.json").exists():
            out = Path(f"runs/{args.task}-seed{args.seed}-{k}")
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
    (out / "config.json").write_text(json.dumps({"task": args.task, "seed": args.seed, "timesteps": total,
                                                 "n_envs": n_envs, "env_kwargs": env_kwargs,
                                                 "ppo": {k: repr(v) for k, v in params.items()}}, indent=1))

    venv = make_vec_env(ENV_ID, n_envs=n_envs, seed=args.seed, env_kwargs=env_kwargs, vec_env_cls=DummyVecEnv)
    eval_env = make_vec_env(ENV_ID, n_envs=1, seed=args.seed + 10_000, env_kwargs=env_kwargs, vec_env_cls=DummyVecEnv)
    gamma = params.get("gamma", 0.99)
    if args.resume:
        model_file, norm_file, steps = found
        venv = VecNormalize.load(str(norm_file), venv) if norm_file else venv
        model = PPO.load(str(model_file), env=venv, device="cpu", tensorboard_log=str(out / "tb"))
        print(f"resuming {out} from step {model.num_timesteps}")
    else:
        if normalize_reward:
            venv = VecNormalize(venv, norm_obs=False, norm_reward=True, gamma=gamma)
        policy = params.pop("policy", "MlpPolicy")
        model = PPO(policy, venv, seed=args.seed, device="cpu", tensorboard_log=str(out / "tb"), verbose=0, **params)
        if imitation.get("episodes", 0) > 0 and not args.no_imitation:
            from agents.imitation import collect, pretrain

            obs, acts = collect(lambda: gym.make(ENV_ID, **env_kwargs), int(imitation["episodes"]),
                                float(imitation.get("noise", 0.15)), args.seed, float(imitation.get("margin", 1.0)))
            mse = pretrain(model, obs, acts, int(imitation.get("epochs", 300)), log_std=float(imitation.get("log_std", -1.6)),
                           seed=args.seed)
            print(f"behaviour cloning of the tracker: {len(obs)} states, action MSE {mse:.4f}")
    if isinstance(model.get_env(), VecNormalize):
        eval_env = VecNormalize(eval_env, norm_obs=False, norm_reward=False, training=False, gamma=gamma)
    callbacks = [
        CheckpointCallback(save_freq=max(args.checkpoint_freq // n_envs, 1), save_path=str(ckpt_dir),
                           save_vecnormalize=True),
        EvalCallback(eval_env, best_model_save_path=str(out), log_path=str(out / "eval"),
                     eval_freq=max(args.eval_freq // n_envs, 1), n_eval_episodes=3, deterministic=True, verbose=0),
    ]
    remaining = total - model.num_timesteps
    start = time.perf_counter()
    if remaining > 0:
        model.learn(total_timesteps=remaining, callback=callbacks, progress_bar=not args.no_progress,
                    reset_num_timesteps=not args.resume, tb_log_name="ppo")
    wall = time.perf_counter() - start
    model.save(str(out / "model.zip"))
    if isinstance(model.get_env(), VecNormalize):
        model.get_env().save(str(out / "vecnormalize.pkl"))
    best = out / "best_model.zip"
    chosen = best if best.exists() else out / "model.zip"

    rows, runs = [], {}
    eval_kwargs = {k: v for k, v in env_kwargs.items() if k != "task"}
    summary, trajs, optimum_info = ev.evaluate("ppo", args.task, args.eval_episodes, chosen, "default", args.seed,
                                               eval_kwargs)
    rows.append(summary)
    runs["ppo"] = trajs
    if not args.no_tracker:
        tsum, ttrajs, _ = ev.evaluate("tracker", args.task, 1, None, "default", args.seed, eval_kwargs)
        rows.append(tsum)
        runs["tracker"] = ttrajs
    result = {"task": args.task, "seed": args.seed, "timesteps": int(model.num_timesteps), "wall_time_s": wall,
              "model": str(chosen), "evaluations": rows}
    (out / "evaluation.json").write_text(json.dumps(result, indent=1))
    ev.plot_trajectories(out / "trajectories.png", optimum_info, runs, f"{args.task}: PPO vs tracker vs optimum")
    learning_curve(out, out / "learning_curve.png")
    print(f"\n{args.task}: {model.num_timesteps} steps in {wall:.0f} s (this session); run directory {out}")
    print(f"planner optimum: time {summary['optimal_time_mean']:.2f} s, length {summary['optimal_length_mean']:.2f}")
    print(ev.format_rows(rows))
    return 0


if __name__ == "__main__":
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    raise SystemExit(main())
