"""Train an agent on a sweeper-env task, then evaluate it beside the tracker and the planner's optimum.

    python train.py                                   # PPO on O-A, hyper-parameters from agents/hyperparams/ppo.yml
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
import ast
import importlib
import inspect
import json
import os
import re
import signal
import sys
import time
import zipfile
from pathlib import Path
from typing import Callable

import yaml

from agents.base import SB3_ALGORITHMS
from sweeper_env.tasks import TASKS, get_task

AGENTS_DIR = Path(__file__).parent / "agents"
#: Keys of a Zoo section that are not arguments of the algorithm's constructor.
ZOO_KEYS = ("n_timesteps", "n_envs", "policy", "normalize", "noise_type", "noise_std")
#: The exit status after a signal stopped training: 128 + its number, as a shell reports a killed command.
SIGNAL_EXIT = {signal.SIGINT: 130, signal.SIGTERM: 143}
#: What a resumed run must share with the run it continues, unless --allow-mismatch.
RESUME_KEYS = ("task", "algo", "env_id", "seed", "n_envs", "env_kwargs", "hyperparams")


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
        raise ValueError(f"{file} has no section {env_id!r}; it has {sorted(data)}")
    return zoo_values(dict(data[env_id]))


def zoo_values(params: dict) -> dict:
    """``policy_kwargs`` and ``normalize`` written as ``dict(...)`` strings, evaluated as the Zoo does (from
    the file or from ``--hyperparams``); a string that is not such an expression is a ValueError naming it."""
    for key in ("policy_kwargs", "normalize"):
        if isinstance(params.get(key), str):
            try:
                params[key] = eval(params[key], {"__builtins__": {}, "dict": dict})  # the RL Zoo's convention
            except Exception as exc:  # any error of the expression means the setting is unusable
                raise ValueError(f"{key}: {params[key]!r} is not a dict(...) expression ({exc})") from None
    return params


def train_settings(env_id: str, file: Path = AGENTS_DIR / "train.yml") -> dict:
    data = yaml.safe_load(file.read_text()) or {}
    return dict(data.get(env_id, {}))


def curve_episodes(task, env_kwargs: dict, count: int = 5, queries: Path | None = None) -> dict:
    """The fixed episodes of the learning curve: ``queries`` (a suite file) where given, a suite of drawn
    queries for the random task (not the test suite), else the default start and ``count - 1`` seeded
    random start headings."""
    if task.random or queries is not None:
        from agents.suites import SUITES, load

        return {"queries": load(queries or SUITES / "random-train-30.json")}
    from sweeper_env.env import SweeperEnv

    drawer = SweeperEnv(**{**env_kwargs, "start_heading": "random"})
    return {"queries": [{}] + [{"heading": drawer.draw_episode(seed=10_000 + k)[1]} for k in range(count - 1)]}


def warn(message: str) -> None:
    print(f"warning: {message}", file=sys.stderr)


def checkpoints(folder: Path) -> list[tuple[int, Path, Path | None]]:
    """The checkpoints in ``folder``, newest first: (steps, model file, its normalisation file or None)."""
    found = []
    for f in folder.glob("rl_model_*_steps.zip"):
        m = re.fullmatch(r"rl_model_(\d+)_steps\.zip", f.name)
        if m:
            norm = folder / f"rl_model_vecnormalize_{m.group(1)}_steps.pkl"
            found.append((int(m.group(1)), f, norm if norm.exists() else None))
    return sorted(found, reverse=True)


def atomic(target: Path, write: Callable[[str], object]) -> None:
    """``write(path)`` to a temporary name beside ``target``, then rename it over ``target``: a kill mid-write
    leaves the old file whole."""
    tmp = target.with_name(f".{target.name}.{os.getpid()}.tmp")
    write(str(tmp))
    os.replace(tmp, target)


def widens(file: Path, space) -> int:
    """How many observation entries ``space`` (a flat Box) appends to those the model in ``file`` was trained
    on, its first entries being the model's own, bounds and all (as an optional part such as the route hint
    adds its entries last); 0 when the spaces are the same or do not compare so."""
    import numpy as np
    from gymnasium import spaces
    from stable_baselines3.common.save_util import load_from_zip_file

    saved = load_from_zip_file(str(file), device="cpu", load_data=True)[0].get("observation_space")
    if not (isinstance(saved, spaces.Box) and isinstance(space, spaces.Box) and saved.shape != space.shape
            and len(saved.shape) == len(space.shape) == 1 and saved.shape[0] < space.shape[0]):
        return 0
    n = saved.shape[0]
    same = np.array_equal(saved.low, space.low[:n]) and np.array_equal(saved.high, space.high[:n])
    return space.shape[0] - n if same else 0


def widened(algo, file: Path, venv, extra: int, seed: int, tb_dir: str | None, kwargs: dict):
    """A new model of ``algo`` on ``venv``, whose observations append ``extra`` entries to the trained model's:
    its weights, with zero weights from the new entries, so the policy and value start as the model's own."""
    import torch
    from stable_baselines3.common.policies import ActorCriticPolicy

    old = algo.load(str(file), device="cpu")
    if not isinstance(old.policy, ActorCriticPolicy):
        raise ValueError(f"{file}: observations with {extra} more entries than the model's can only be added to an "
                         f"actor-critic policy (PPO, A2C), not to {type(old.policy).__name__}")
    model = algo(old.policy_class, venv, seed=seed, device="cpu", tensorboard_log=tb_dir, verbose=0,
                 policy_kwargs=dict(old.policy_kwargs), **kwargs)
    target, n = model.policy.state_dict(), old.observation_space.shape[0]
    for key, value in old.policy.state_dict().items():
        t = target[key]
        if t.shape == value.shape:
            t.copy_(value)
        elif t.ndim == 2 and t.shape == (value.shape[0], n + extra) and value.shape[1] == n:
            t.zero_()
            t[:, :n] = value  # a first layer: the new entries start with no weight
        else:
            raise ValueError(f"{file}: {key} has shape {tuple(value.shape)}, the widened policy's {tuple(t.shape)}")
    with torch.no_grad():
        model.policy.load_state_dict(target)
    return model


def load_trained(algo, file: Path, venv, seed: int, tb_dir: str | None, algo_kwargs: dict):
    """A trained model to go on from, on ``venv``, with this run's hyper-parameters and seed and its step count
    at 0 (the RL Zoo's --trained-agent). The network is the model's own: of ``policy_kwargs`` only
    ``log_std_init`` applies, and it resets a Gaussian policy's spread (a trained model's may be too wide
    for fine-tuning where a little noise collides). Where the env's observations append entries to the
    model's (an actor-critic policy trained without the route hint, say), the new entries get zero weights
    (:func:`widened`): the run starts from the model's behaviour and learns to use them.

    Raises ValueError where the model's observation or action space is not the env's otherwise.
    """
    import torch

    kwargs = {k: v for k, v in algo_kwargs.items() if k != "policy_kwargs"}
    extra = widens(file, venv.observation_space)
    if extra:
        model = widened(algo, file, venv, extra, seed, tb_dir, kwargs)
    else:
        model = algo.load(str(file), env=venv, device="cpu", tensorboard_log=tb_dir, seed=seed, verbose=0, **kwargs)
    model.num_timesteps = 0  # a new run: its steps, curve and checkpoints count from here
    log_std = (algo_kwargs.get("policy_kwargs") or {}).get("log_std_init")
    if log_std is not None:
        if not hasattr(model.policy, "log_std"):
            raise ValueError(f"policy_kwargs log_std_init: the {type(model.policy).__name__} of {file} has no log_std")
        with torch.no_grad():
            model.policy.log_std.fill_(float(log_std))
    return model


def carried_normalizer(file: Path, norm):
    """``norm`` (this run's VecNormalize) with the return statistics of the one pickled in ``file``, whose
    observations were fewer; refused where it normalised them (its statistics do not fit these)."""
    import pickle

    with open(file, "rb") as f:
        saved = pickle.load(f)
    if saved.norm_obs:
        raise ValueError(f"{file} normalises observations of shape {saved.obs_rms.mean.shape}; the env's are "
                         f"{norm.observation_space.shape}")
    norm.ret_rms = saved.ret_rms
    return norm


def zip_ok(file: Path) -> bool:
    """Whether ``file`` is a whole zip archive (SB3's own writes are not atomic, so a kill can truncate one)."""
    try:
        with zipfile.ZipFile(file) as z:
            return z.testzip() is None
    except (OSError, zipfile.BadZipFile):
        return False


class SignalStop:
    """While active, SIGINT and SIGTERM only record the signal (training checks it at every step); the
    previous handlers come back at the first signal, so a second one acts at once."""

    def __init__(self):
        self.signum: int | None = None
        self._previous: dict = {}

    def _handle(self, signum, frame) -> None:
        self.signum = signum
        self._restore()

    def _restore(self) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous = {}

    def __enter__(self) -> "SignalStop":
        self._previous = {sig: signal.signal(sig, self._handle) for sig in SIGNAL_EXIT}
        return self

    def __exit__(self, *exc) -> None:
        self._restore()


def _plain(value):
    """``value`` as JSON sees it (tuples are lists), to compare a command line with a stored config."""
    return json.loads(json.dumps(value, default=repr))


def mismatches(stored: dict | None, current: dict) -> list[str]:
    """How the command line's run settings differ from the run's config.json (n_timesteps may differ)."""
    if stored is None:
        return ["the run directory has no readable config.json to compare with"]
    out = []
    for key in RESUME_KEYS:
        old, new = _plain(stored.get(key)), _plain(current[key])
        if key == "hyperparams":
            old, new = ({k: v for k, v in (d or {}).items() if k != "n_timesteps"} for d in (old, new))
        if key in stored and old != new:
            out.append(f"{key}: the run has {old!r}, this command line {new!r}")
    return out


def trim_curve(out: Path, steps: int) -> None:
    """Before resuming at ``steps``: drop learning-curve points after it (they evaluated training the resume
    discards), so the curve goes on from there; an unreadable curve is moved aside with a warning."""
    file = out / "eval" / "curve.json"
    if not file.exists():
        return
    try:
        points = json.loads(file.read_text())
        kept = [p for p in points if int(p["timesteps"]) <= steps]
    except (OSError, ValueError, TypeError, KeyError) as exc:  # TypeError, KeyError: not a list of points
        aside = file.with_name(file.name + ".unreadable")
        os.replace(file, aside)
        warn(f"{file} is unreadable ({exc}); moved to {aside}, the learning curve starts again")
        return
    if len(kept) < len(points):
        print(f"dropping {len(points) - len(kept)} learning-curve points after step {steps}")
        atomic(file, lambda f: Path(f).write_text(json.dumps(kept, indent=1)))


def save_state(model, out: Path, ckpt_dir: Path) -> list[str]:
    """The model and its normalisation as model.zip, vecnormalize.pkl and a checkpoint at this step (so a
    resume continues from here), each written atomically; returns the files written."""
    steps = model.num_timesteps
    norm = model.get_vec_normalize_env()
    ckpt_dir.mkdir(parents=True, exist_ok=True)
    files = [(out / "model.zip", model.save)]
    if norm is not None:  # a checkpoint's normalisation first: its model file means both are whole
        files += [(out / "vecnormalize.pkl", norm.save), (ckpt_dir / f"rl_model_vecnormalize_{steps}_steps.pkl", norm.save)]
    files.append((ckpt_dir / f"rl_model_{steps}_steps.zip", model.save))
    for target, write in files:
        atomic(target, write)
    return [str(target.relative_to(out)) for target, _ in files]


def _count(minimum: int, maximum: int | None = None) -> Callable[[str], int]:
    """An argparse type: a whole number in [minimum, maximum], else an error naming the option."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
        if value < minimum or (maximum is not None and value > maximum):
            limit = f">= {minimum}" if maximum is None else f"in [{minimum}, {maximum}]"
            raise argparse.ArgumentTypeError(f"must be {limit}, got {value}")
        return value
    return parse


def parse_args(argv=None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--algo", default="ppo", choices=list(SB3_ALGORITHMS))
    ap.add_argument("--task", default="O-A", choices=list(TASKS))
    ap.add_argument("--timesteps", type=_count(1), help="total environment steps (default: the Zoo file's n_timesteps)")
    ap.add_argument("--n-envs", type=_count(1), help="parallel environments (default: the Zoo file's n_envs)")
    ap.add_argument("--seed", type=_count(0, 2**32 - 1), default=0)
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
    ap.add_argument("--eval-episodes", type=_count(1), default=50, help="episodes of the final evaluation")
    ap.add_argument("--eval-freq", type=_count(1), default=20000, help="steps between periodic evaluations")
    ap.add_argument("--curve-episodes", type=_count(1), default=5,
                    help="episodes of each periodic evaluation on a fixed-start task: the default start and N-1 "
                         "seeded random start headings (the random task uses its 30-query training suite)")
    ap.add_argument("--curve-queries", type=Path, metavar="FILE",
                    help="the learning curve's episodes (and the best model's choice): exactly the queries of this "
                         "suite file, for the random task (default: agents/suites/random-train-30.json)")
    ap.add_argument("--checkpoint-freq", type=_count(1), default=20000, help="steps between checkpoints")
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
    from agents import evaluate as ev
    from agents.base import normalizer_file, sb3_class
    from agents.callbacks import QueryEvalCallback, curve
    from agents.plots import learning_curve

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
        for key in ("imitation", "imitation_wall_s", "trained_agent"):  # how the first session started, and its cost
            if stored and key in stored:
                config[key] = stored[key]
        if differ:
            config["previous"] = stored
    elif (out / "model.zip").exists() or found:
        print(f"error: {out} already holds a run; use --resume to continue it or --out for a new one", file=sys.stderr)
        return 2

    # Everything the command line can get wrong is checked before the run directory exists, so a refused
    # run leaves nothing behind (nor shifts the next default run's number).
    algo = sb3_class(args.algo)
    unknown = sorted(set(algo_kwargs) - set(inspect.signature(algo.__init__).parameters))
    if unknown:
        print(f"error: --hyperparams/{conf_file.name}: {args.algo} takes no {unknown}", file=sys.stderr)
        return 2
    from agents.imitation import clone

    settable = set(inspect.signature(clone).parameters) - {"model", "make_env", "seed", "log"}
    if unknown := sorted(set(imitation) - settable):
        print(f"error: --imitation/train.yml: imitation takes no {unknown}; it takes {sorted(settable)}", file=sys.stderr)
        return 2
    if args.curve_queries is not None:
        from agents.suites import load

        if not task.random:
            print("error: --curve-queries gives each episode's start, heading and goal: use it with --task random",
                  file=sys.stderr)
            return 2
        try:
            load(args.curve_queries)
        except ValueError as exc:
            print(f"error: --curve-queries: {exc}", file=sys.stderr)
            return 2
    try:
        gym.make(env_id, **args.env_kwargs).close()
    except (TypeError, ValueError) as exc:
        print(f"error: --env-kwargs: {exc}", file=sys.stderr)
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

        from agents.vec_env import GymnasiumVecEnv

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
            clone(model, lambda: gym.make(env_id, **args.env_kwargs), seed=args.seed, **imitation)
            config["imitation_wall_s"] = time.perf_counter() - began
    out.mkdir(parents=True, exist_ok=True)
    atomic(out / "config.json", lambda f: Path(f).write_text(json.dumps(config, indent=1, default=repr)))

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
    task_name = args.task if not task.random else "random"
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


if __name__ == "__main__":
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    raise SystemExit(main())
