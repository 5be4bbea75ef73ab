"""Train an agent on a sweeper-env task, then evaluate it beside the tracker and the planner's optimum.

    python train.py                                   # PPO on O-A (installed: sweeper-train), hyper-parameters from agents/hyperparams/ppo.yml
    python train.py --algo sac --task O-B --timesteps 500000 --seed 1 --out runs/O-B-sac-1
    python train.py --hyperparams learning_rate:3e-4 n_envs:4 --env-kwargs shaping:0.5
    python train.py --out runs/O-B-1 --resume         # continue a killed run from its last checkpoint
    python train.py --task O-A-B-C-O --trained-agent agents/pretrained/O-A-B-C-O.zip --env-kwargs route_hint:True
                                                      # fine-tune a trained model (the shipped tour's options)

Hyper-parameters are read in RL Baselines3 Zoo's format (one section per registered environment id, in
``agents/hyperparams/ALGO.yml``); train.py's own settings (the behaviour-cloning warm start) come from
``agents/train.yml``. A run directory holds the model (model.zip, best_model.zip), the reward
normalisation (vecnormalize.pkl), checkpoints, TensorBoard logs (tb/), the periodic evaluations (eval/),
evaluation.json and the plots.

Nothing is lost to a stop. SIGINT (Ctrl-C) or SIGTERM during training stops it at the next step and saves
the model, the normalisation and a checkpoint at that step (the periodic evaluations are on disk already),
then exits with 130 or 143; a second signal stops at once. Every file is written whole or not at all.
``--resume`` continues from the newest checkpoint that loads, falling back past a damaged one, appends to
the evaluation history, and refuses a command line that disagrees with the run's config.json unless
``--allow-mismatch``. A run that fails before training starts leaves no run directory behind.
"""

from __future__ import annotations

import argparse
import importlib
import inspect
import json
import os
import signal
import sys
import time
from pathlib import Path

import yaml

from .hyper import AGENTS_DIR, ZOO_KEYS, StoreDict, count_type, load_hyperparams, train_settings, zoo_values
from .models import carried_normalizer, load_trained, widens
from .registry import SB3_ALGORITHMS
from .runs import SIGNAL_EXIT, SignalStop, atomic, checkpoints, mismatches, save_state, trim_curve, warn, zip_ok
from sweeper_env.tasks import TASKS, get_task


def curve_episodes(task, env_kwargs: dict, count: int = 5, queries: Path | None = None) -> dict:
    """The fixed episodes of the learning curve: ``queries`` (a suite file) where given, a suite of drawn
    queries for the random task (not the test suite), else the default start and ``count - 1`` seeded
    random start headings."""
    if task.random or queries is not None:
        from .suites import SUITES, load

        default = f"{task.name}-train-30.json" if task.scene is not None or task.movers else "random-train-30.json"
        return {"queries": load(queries or SUITES / default)}
    from sweeper_env.env import SweeperEnv

    drawer = SweeperEnv(**{**env_kwargs, "start_heading": "random"})
    return {"queries": [{}] + [{"heading": drawer.draw_episode(seed=10_000 + k)[1]} for k in range(count - 1)]}


def parse_args(argv=None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--algo", default="ppo", choices=list(SB3_ALGORITHMS))
    ap.add_argument("--task", default="O-A", choices=list(TASKS))
    ap.add_argument("--timesteps", type=count_type(1), help="total environment steps (default: the Zoo file's n_timesteps)")
    ap.add_argument("--n-envs", type=count_type(1), help="parallel environments (default: the Zoo file's n_envs)")
    ap.add_argument("--seed", type=count_type(0, 2**32 - 1), default=0)
    ap.add_argument("--out", help="run directory (default: runs/TASK-ALGO-seedSEED, numbered on if taken)")
    ap.add_argument("--resume", action="store_true", help="continue from the run directory's last checkpoint")
    ap.add_argument("-i", "--trained-agent", type=Path, metavar="MODEL",
                    help="start from this trained model (a .zip of the same algorithm and spaces) instead of a new "
                         "policy and its imitation warm start, as the RL Zoo's --trained-agent")
    ap.add_argument("--allow-mismatch", action="store_true",
                    help="with --resume: continue even if the command line's settings differ from the run's")
    ap.add_argument("--conf-file", type=Path, help="Zoo-format hyper-parameters (default: agents/hyperparams/ALGO.yml)")
    ap.add_argument("--hyperparams", nargs="+", action=StoreDict, default={}, metavar="KEY:VALUE",
                    help="override hyper-parameters, e.g. learning_rate:3e-4 n_envs:4")
    ap.add_argument("--env-kwargs", nargs="+", action=StoreDict, default={}, metavar="KEY:VALUE",
                    help="override the registered id's env options, e.g. shaping:0.5")
    ap.add_argument("--imitation", nargs="+", action=StoreDict, default={}, metavar="KEY:VALUE",
                    help="override agents/train.yml's imitation settings, e.g. episodes:100 replan:1.0")
    ap.add_argument("--eval-episodes", type=count_type(1), default=50, help="episodes of the final evaluation")
    ap.add_argument("--eval-freq", type=count_type(1), default=20000, help="steps between periodic evaluations")
    ap.add_argument("--curve-episodes", type=count_type(1), default=5,
                    help="episodes of each periodic evaluation on a fixed-start task: the default start and N-1 "
                         "seeded random start headings (the random task uses its 30-query training suite)")
    ap.add_argument("--curve-queries", type=Path, metavar="FILE",
                    help="the learning curve's episodes (and the best model's choice): exactly the queries of this "
                         "suite file, for the random task (default: agents/suites/random-train-30.json)")
    ap.add_argument("--checkpoint-freq", type=count_type(1), default=20000, help="steps between checkpoints")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    ap.add_argument("--no-tracker", action="store_true", help="leave the tracker out of the final table")
    ap.add_argument("--no-imitation", action="store_true", help="skip the behaviour-cloning warm start")
    return ap.parse_args(argv)


def main(argv=None) -> int:
    args = parse_args(argv)
    if args.allow_mismatch and not args.resume:
        print("error: --allow-mismatch goes with --resume", file=sys.stderr)
        return 2
    if args.trained_agent is not None:
        if args.resume:
            print("error: --trained-agent starts a new run; --resume continues one from its own checkpoint", file=sys.stderr)
            return 2
        if not zip_ok(args.trained_agent):
            print(f"error: --trained-agent {args.trained_agent}: not a readable model .zip", file=sys.stderr)
            return 2
    import gymnasium as gym
    import torch
    from stable_baselines3.common.callbacks import CheckpointCallback, ConvertCallback
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.noise import NormalActionNoise
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    import numpy as np

    import sweeper_env  # noqa: F401  (registers the environments)
    from . import evaluate as ev
    from .base import normalizer_file
    from .registry import sb3_class
    from .callbacks import QueryEvalCallback, curve
    from .plots import learning_curve

    torch.set_num_threads(1)  # small MLPs train faster on one thread here
    task = get_task(args.task)
    env_id = task.env_id
    conf_file = args.conf_file or AGENTS_DIR / "hyperparams" / f"{args.algo}.yml"
    try:
        params = load_hyperparams(env_id, conf_file)
    except (OSError, ValueError, yaml.YAMLError) as exc:
        print(f"error: --conf-file {conf_file}: {' '.join(str(exc).split())}", file=sys.stderr)  # one line
        return 2
    try:
        params = zoo_values({**params, **args.hyperparams})
    except ValueError as exc:
        print(f"error: --hyperparams: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    total = args.timesteps if args.timesteps is not None else int(params.get("n_timesteps"))
    n_envs = args.n_envs if args.n_envs is not None else int(params.get("n_envs", 1))
    normalize = params.get("normalize", False)
    policy = params.get("policy", "MlpPolicy")
    noise_type, noise_std = params.get("noise_type"), float(params.get("noise_std", 0.1))
    algo_kwargs = {k: v for k, v in params.items() if k not in ZOO_KEYS}
    env_kwargs = {**gym.spec(env_id).kwargs, **args.env_kwargs}
    imitation = {**(train_settings(env_id).get("imitation", {}) or {}), **args.imitation}
    cloned_with = {} if args.no_imitation or args.trained_agent else imitation  # what this run clones with
    config = {"task": args.task, "algo": args.algo, "env_id": env_id, "seed": args.seed, "timesteps": total,
              "n_envs": n_envs, "env_kwargs": env_kwargs, "hyperparams": {k: repr(v) for k, v in params.items()},
              "imitation": cloned_with, "curve_queries": None if args.curve_queries is None else str(args.curve_queries)}
    if args.trained_agent is not None:
        config["trained_agent"] = str(args.trained_agent)
    out = Path(args.out or f"runs/{args.task}-{args.algo}-seed{args.seed}")
    if out.exists() and not out.is_dir():
        print(f"error: --out {out} is a file; the run folder must be a folder (or not exist yet)", file=sys.stderr)
        return 2
    if args.out is None and not args.resume:
        # like the RL Zoo: a default run folder that is taken gets the next free number
        k = 2
        while (out / "config.json").exists():
            out = Path(f"runs/{args.task}-{args.algo}-seed{args.seed}-{k}")
            k += 1
    ckpt_dir = out / "checkpoints"
    found = checkpoints(ckpt_dir)
    if args.resume:
        if not found:
            print(f"error: --resume but no checkpoint in {ckpt_dir}", file=sys.stderr)
            return 2
        try:
            stored = json.loads((out / "config.json").read_text())
        except (OSError, ValueError):
            stored = None
        differ = mismatches(stored, config)
        if differ and not args.allow_mismatch:
            print(f"error: --resume of {out} with other settings ({'; '.join(differ)}); use the run's settings "
                  f"or pass --allow-mismatch", file=sys.stderr)
            return 2
        for line in differ:
            warn(f"resuming with other settings (--allow-mismatch): {line}")
        # how the first session started, and its cost
        for key in ("imitation", "imitation_wall_s", "imitation_interrupted", "trained_agent"):
            if stored and key in stored:
                config[key] = stored[key]
        if differ:
            config["previous"] = stored
    elif (out / "model.zip").exists() or found:
        print(f"error: {out} already holds a run; use --resume to continue it or --out for a new one", file=sys.stderr)
        return 2
    elif (out / "config.json").exists() or (out / "eval").exists():
        # a run that stopped before its first checkpoint: nothing to resume, and a new run there would append
        # to its curve
        print(f"error: {out} holds a run that stopped before its first checkpoint (nothing to resume); use --out "
              f"for a new run, or delete {out} to start it again", file=sys.stderr)
        return 2

    # Everything the command line can get wrong is checked before the run directory exists, so a refused
    # run leaves nothing behind (nor shifts the next default run's number).
    algo = sb3_class(args.algo)
    unknown = sorted(set(algo_kwargs) - set(inspect.signature(algo.__init__).parameters))
    if unknown:
        print(f"error: --hyperparams/{conf_file.name}: {args.algo} takes no {unknown}", file=sys.stderr)
        return 2
    from .imitation import clone

    settable = set(inspect.signature(clone).parameters) - {"model", "make_env", "seed", "log"}
    if unknown := sorted(set(imitation) - settable):
        print(f"error: --imitation/train.yml: imitation takes no {unknown}; it takes {sorted(settable)}", file=sys.stderr)
        return 2
    if args.curve_queries is not None:
        from .suites import load

        if not task.random:
            print("error: --curve-queries gives each episode's start, heading and goal: use it with --task random",
                  file=sys.stderr)
            return 2
        try:
            from .suites import validate

            from .suites import on_drawn_scenes

            curve = load(args.curve_queries)
            if on_drawn_scenes(curve) != (task.scene is not None):
                raise ValueError(f"{args.curve_queries} is {'on drawn scenes' if on_drawn_scenes(curve) else 'on one scene'}, "
                                 f"task {task.name} {'draws its scenes' if task.scene else 'is on one scene'}")
            validate(curve, args.curve_queries, scenes=task.scene or "random")
        except ValueError as exc:
            print(f"error: --curve-queries: {exc}", file=sys.stderr)
            return 2
    try:  # the options, and that they can start an episode (a heading interval with no legal heading cannot)
        probe = gym.make(env_id, **args.env_kwargs)
        probe.reset(seed=args.seed)
        probe.close()
    except (TypeError, ValueError) as exc:
        print(f"error: --env-kwargs: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    for key, low, high in (("gamma", 0.0, 1.0), ("gae_lambda", 0.0, 1.0)):
        value = algo_kwargs.get(key)
        if value is not None and not (isinstance(value, (int, float)) and low < value <= high):
            print(f"error: --hyperparams/{conf_file.name}: {key} must be in ({low:g}, {high:g}], got {value!r}", file=sys.stderr)
            return 2
    try:
        importlib.import_module("torch.utils.tensorboard")  # what SB3 needs for tensorboard_log
        tb_dir = str(out / "tb")
    except ImportError:
        warn("tensorboard is not installed: training without TensorBoard logs (pip install tensorboard)")
        tb_dir = None

    if n_envs > 1:  # the native vector env: every sub-env's step in one batched numpy pass
        from gymnasium.vector import AutoresetMode
        from stable_baselines3.common.vec_env import VecMonitor

        from .vec_env import GymnasiumVecEnv

        venv = VecMonitor(GymnasiumVecEnv(gym.make_vec(env_id, num_envs=n_envs, vectorization_mode="vector_entry_point",
                                                       autoreset_mode=AutoresetMode.SAME_STEP, **args.env_kwargs)))
        venv.seed(args.seed)
    else:
        venv = make_vec_env(env_id, n_envs=1, seed=args.seed, env_kwargs=args.env_kwargs, vec_env_cls=DummyVecEnv)
    gamma = algo_kwargs.get("gamma", 0.99)
    if args.resume:
        model = None
        for steps, model_file, norm_file in found:
            if normalize and norm_file is None:
                warn(f"checkpoint {model_file} has no normalisation file beside it; trying the one before")
                continue
            try:
                env = VecNormalize.load(str(norm_file), venv) if norm_file else venv
                model = algo.load(str(model_file), env=env, device="cpu", tensorboard_log=tb_dir)
                break
            except Exception as exc:  # a truncated zip or pickle fails in many ways; any means unusable
                warn(f"checkpoint {model_file} does not load ({type(exc).__name__}: {exc}); trying the one before")
        if model is None:
            print(f"error: no checkpoint in {ckpt_dir} loads", file=sys.stderr)
            return 2
        print(f"resuming {out} from step {model.num_timesteps}")
    else:
        if normalize:
            beside = normalizer_file(args.trained_agent) if args.trained_agent is not None else None
            if beside is not None and widens(args.trained_agent, venv.observation_space):
                try:
                    venv = carried_normalizer(beside, VecNormalize(venv, gamma=gamma, **(normalize if isinstance(normalize, dict) else {})))
                except ValueError as exc:
                    print(f"error: --trained-agent {args.trained_agent}: {exc}", file=sys.stderr)
                    return 2
            elif beside is not None:  # the trained model's reward statistics go on, as in the RL Zoo
                venv = VecNormalize.load(str(beside), venv)
                venv.training, venv.gamma = True, gamma
            else:
                venv = VecNormalize(venv, gamma=gamma, **(normalize if isinstance(normalize, dict) else {}))
        if noise_type == "normal":
            algo_kwargs["action_noise"] = NormalActionNoise(np.zeros(2), noise_std * np.ones(2))
        try:
            if args.trained_agent is not None:
                model = load_trained(algo, args.trained_agent, venv, args.seed, tb_dir, algo_kwargs)
            else:
                model = algo(policy, venv, seed=args.seed, device="cpu", tensorboard_log=tb_dir, verbose=0, **algo_kwargs)
        except (TypeError, ValueError, AssertionError, KeyError) as exc:  # SB3 checks its arguments with asserts too
            source = f"--trained-agent {args.trained_agent}" if args.trained_agent is not None else f"--hyperparams/{conf_file.name}"
            print(f"error: {source}: {args.algo} refuses it: {' '.join(str(exc).split())}", file=sys.stderr)
            return 2
        if cloned_with.get("episodes", 0) > 0:
            began = time.perf_counter()
            # Ctrl-C while cloning (21-80 min on the random task) keeps what it learnt: KeyboardInterrupt even
            # where SIGINT came in ignored (a background job of a non-interactive shell)
            previous = signal.signal(signal.SIGINT, signal.default_int_handler)
            try:
                clone(model, lambda: gym.make(env_id, **args.env_kwargs), seed=args.seed, **imitation)
            except KeyboardInterrupt:
                config["imitation_interrupted"] = True
            finally:
                signal.signal(signal.SIGINT, previous)
            config["imitation_wall_s"] = time.perf_counter() - began
    out.mkdir(parents=True, exist_ok=True)
    atomic(out / "config.json", lambda f: Path(f).write_text(json.dumps(config, indent=1, default=repr)))
    if config.get("imitation_interrupted") and not args.resume:
        saved = save_state(model, out, ckpt_dir)
        print(f"SIGINT during the imitation warm start: saved the policy cloned so far ({', '.join(saved)}) in "
              f"{out}; PPO goes on from it with: python train.py --out {out} --resume", file=sys.stderr)
        return SIGNAL_EXIT[signal.SIGINT]

    earlier = 0.0  # learning seconds of the sessions before this one (from the curve's last kept point)
    if args.resume:
        trim_curve(out, model.num_timesteps)
        earlier = float((curve(out) or [{}])[-1].get("wall_s", 0.0))
    stop = SignalStop()
    callbacks = [
        CheckpointCallback(save_freq=max(args.checkpoint_freq // n_envs, 1), save_path=str(ckpt_dir),
                           save_vecnormalize=True),
        QueryEvalCallback(lambda: gym.make(env_id, **ev.judged_kwargs(args.env_kwargs)), args.eval_freq, out,
                          args.algo, args.task, wall_offset=earlier,
                          **curve_episodes(task, ev.judged_kwargs(env_kwargs), args.curve_episodes, args.curve_queries)),
        ConvertCallback(lambda _locals, _globals: stop.signum is None),  # False ends learn() cleanly
    ]
    first_step, remaining = model.num_timesteps, total - model.num_timesteps
    start = time.perf_counter()
    if remaining > 0:
        with stop:
            model.learn(total_timesteps=remaining, callback=callbacks, progress_bar=not args.no_progress,
                        reset_num_timesteps=not args.resume, tb_log_name=args.algo)
    else:
        print(f"nothing to train: the run is at step {model.num_timesteps}, --timesteps is {total}")
    wall = time.perf_counter() - start
    total_wall = earlier + wall
    saved = save_state(model, out, ckpt_dir)
    if stop.signum is not None:
        name = signal.Signals(stop.signum).name
        print(f"{name} at step {model.num_timesteps}: saved {', '.join(saved)} in {out}, and {len(curve(out))} "
              f"learning-curve points in eval/curve.json; continue with: python train.py --out {out} --resume",
              file=sys.stderr)
        return SIGNAL_EXIT[stop.signum]
    best = out / "best_model.zip"
    chosen = best if zip_ok(best) else out / "model.zip"
    if best.exists() and chosen != best:
        warn(f"{best} is damaged; evaluating {chosen} instead")

    rows, runs = [], {}
    # judged by the task's rule: a training-only stricter one (safety_margin) is left out
    eval_kwargs = {k: v for k, v in ev.judged_kwargs(env_kwargs).items() if k != "task"}
    task_name = args.task
    # the run's own start heading: a run trained on random headings is judged on random headings
    heading = "default" if env_kwargs.get("start_heading") is None else env_kwargs["start_heading"]
    summary, trajs, optimum_info = ev.evaluate(args.algo, task_name, args.eval_episodes, chosen, heading, args.seed,
                                               eval_kwargs)
    rows.append(summary)
    runs[args.algo] = trajs
    if not args.no_tracker:
        tsum, ttrajs, _ = ev.evaluate("tracker", task_name, 1, None, heading, args.seed, eval_kwargs)
        rows.append(tsum)
        runs["tracker"] = ttrajs
    result = {"task": args.task, "algo": args.algo, "seed": args.seed, "timesteps": int(model.num_timesteps),
              "wall_time_s": total_wall, "imitation_wall_s": config.get("imitation_wall_s"), "model": str(chosen),
              "evaluations": rows}
    (out / "evaluation.json").write_text(json.dumps(result, indent=1))
    ev.plot_trajectories(out / "trajectories.png", optimum_info, runs, f"{args.task}: {args.algo} vs tracker vs optimum")
    learning_curve(out, out / "learning_curve.png")
    trained = model.num_timesteps - first_step
    print(f"\n{args.task}: {model.num_timesteps} steps in {total_wall:.0f} s of learning (this session: {trained / max(wall, 1e-9):.0f} steps/s "
          f"with {n_envs} envs); run directory {out}")
    print(f"planner optimum: time {summary['optimal_time_mean']:.2f} s, length {summary['optimal_length_mean']:.2f}")
    print(ev.format_rows(rows))
    return 0


def cli() -> None:
    """The ``sweeper-train`` console script (and ``python train.py``)."""
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    raise SystemExit(main())


if __name__ == "__main__":
    cli()
