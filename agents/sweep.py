"""Training sweeps as Ray Tune trials: ``python -m agents.sweep --tasks O-A,O-B --seeds 0-4 [--address ADDR]``.

Each trial is one ``train.py`` run (task x seed x algorithm), in a process of its own, writing its run
folder ``OUT/TASK-ALGO-seedSEED`` with its evaluation.json; the sweep then prints ``agents.summarize``'s
results table over them. Arguments after ``--`` go to every train.py run::

    python -m agents.sweep --tasks O-A,O-B --seeds 0-4 -- --timesteps 100000 --n-envs 4

Ray runs the trials on this machine by default (``ray.init(num_cpus=...)``) or on a cluster
(``--address auto`` or ``ray://HOST:10001``). On a cluster the repository must be installed on every node,
and OUT should be storage that every node sees; the trials also report their evaluation to Tune, so the
sweep writes a missing evaluation.json from it, and the table is whole either way.

A failed trial (train.py exits non-zero, or its node dies) is retried up to ``--retries`` times; a retry
resumes from the run's last checkpoint. A trial that still fails is listed with its error, and the sweep
exits with status 1: no trial is dropped without a word. A run folder that already holds an evaluation.json
counts as done, so running the same sweep again only trains what is missing.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

from .registry import SB3_ALGORITHMS
from .summarize import table
from sweeper_env.tasks import TASKS

#: A trial runs the training module of this very package (``agents`` in a checkout, ``sweeper_agents``
#: installed), so a sweep needs no checkout.
TRAIN_MODULE = f"{__package__}.training"
#: The folder the package is imported from: a checkout's root, or site-packages when installed.
ROOT = Path(__file__).resolve().parent.parent
#: Whether this is a checkout (``agents/`` beside ``sweeper_env/``): its root then travels to a cluster's nodes.
CHECKOUT = (ROOT / "agents" / "training.py").exists() and (ROOT / "sweeper_env").is_dir()
#: The lines of a failed train.py's output kept in the trial's error.
ERROR_TAIL = 20


def seed_list(text: str) -> list[int]:
    """``"0-4"`` -> [0, 1, 2, 3, 4]; ``"0,3,7"`` and mixes (``"0-2,9"``) too."""
    seeds: list[int] = []
    for part in text.split(","):
        lo, sep, hi = part.strip().partition("-")
        try:
            first, last = int(lo), int(hi) if sep else int(lo)
        except ValueError:
            raise argparse.ArgumentTypeError(f"seeds are whole numbers or ranges like 0-4, got {part!r}") from None
        if first < 0 or last < first:
            raise argparse.ArgumentTypeError(f"{part!r} is not a range of seeds >= 0")
        seeds += [s for s in range(first, last + 1) if s not in seeds]
    return seeds


def task_list(text: str) -> list[str]:
    names = [t.strip() for t in text.split(",") if t.strip()]
    unknown = [t for t in names if t not in TASKS]
    if unknown or not names:
        raise argparse.ArgumentTypeError(f"unknown task(s) {unknown or text!r}; tasks are {list(TASKS)}")
    return names


def run_dir(out: Path, task: str, algo: str, seed: int) -> Path:
    return out / f"{task}-{algo}-seed{seed}"


def train_command(config: dict, folder: Path, extra: list[str]) -> list[str]:
    """The train.py command line of one trial; it resumes when an earlier attempt left a checkpoint."""
    cmd = [sys.executable, "-m", TRAIN_MODULE, "--task", config["task"], "--algo", config["algo"],
           "--seed", str(config["seed"]), "--out", str(folder), "--no-progress", *extra]
    if any((folder / "checkpoints").glob("rl_model_*_steps.zip")):
        cmd.append("--resume")
    return cmd


def trial(config: dict) -> None:
    """One Ray Tune trial: run the training module (unless its evaluation.json is there), report its evaluation."""
    from ray import tune

    folder = run_dir(Path(config["out"]), config["task"], config["algo"], config["seed"])
    result = folder / "evaluation.json"
    if not result.exists():
        cmd = train_command(config, folder, config["extra"])
        env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))}
        done = subprocess.run(cmd, env=env, capture_output=True, text=True)
        folder.mkdir(parents=True, exist_ok=True)
        (folder / "train.log").write_text(done.stdout + done.stderr)
        if done.returncode != 0:
            tail = "\n".join((done.stdout + done.stderr).strip().splitlines()[-ERROR_TAIL:])
            raise RuntimeError(f"training exited with {done.returncode}: {' '.join(cmd)}\n{tail}")
    run = json.loads(result.read_text())
    learned = next(e for e in run["evaluations"] if e["agent"] == config["algo"])
    tune.report({"success_rate": learned["success_rate"], "time_ratio": learned["time_ratio_mean"],
                 "timesteps": run["timesteps"], "evaluation": json.dumps(run)})


def parse_args(argv=None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog="python -m agents.sweep", description=__doc__.split("\n")[0],
                                 epilog="Arguments after -- are passed to every train.py run.")
    ap.add_argument("--tasks", type=task_list, default=task_list("O-A"), help="comma-separated tasks (default O-A)")
    ap.add_argument("--seeds", type=seed_list, default=seed_list("0-2"), help="seeds, e.g. 0-4 or 0,3 (default 0-2)")
    ap.add_argument("--algos", default="ppo", help=f"comma-separated algorithms among {list(SB3_ALGORITHMS)}")
    ap.add_argument("--out", type=Path, default=Path("runs/sweep"), help="where the run folders go")
    ap.add_argument("--address", help="a Ray cluster to run on (auto, or ray://HOST:PORT); default: this machine")
    ap.add_argument("--num-cpus", type=int, default=None, help="CPUs of the local Ray (default: all)")
    ap.add_argument("--cpus-per-trial", type=float, default=1.0, help="CPUs each trial asks for (default 1)")
    ap.add_argument("--retries", type=int, default=2, help="attempts after a trial's first failure (default 2)")
    argv = list(sys.argv[1:] if argv is None else argv)
    extra = argv[argv.index("--") + 1:] if "--" in argv else []
    args = ap.parse_args(argv[:argv.index("--")] if "--" in argv else argv)
    args.extra = extra
    args.algos = [a.strip() for a in args.algos.split(",") if a.strip()]
    bad = [a for a in args.algos if a not in SB3_ALGORITHMS]
    if bad or not args.algos:
        ap.error(f"--algos: unknown {bad or args.algos}; choose among {list(SB3_ALGORITHMS)}")
    if args.retries < 0 or args.cpus_per_trial <= 0:
        ap.error("--retries must be >= 0 and --cpus-per-trial > 0")
    for flag in ("--task", "--seed", "--out", "--algo", "--resume"):
        if flag in extra:
            ap.error(f"{flag} after -- would override the sweep's own; use --tasks/--seeds/--out/--algos")
    return args


def main(argv=None) -> int:
    args = parse_args(argv)
    import ray
    from ray import tune

    out = args.out.resolve()
    out.mkdir(parents=True, exist_ok=True)
    if args.address:  # a checkout travels to the nodes as their working directory (runs and models left out);
        # an installed package must be installed on every node
        ray.init(address=args.address, log_to_driver=False,
                 runtime_env={"working_dir": str(ROOT), "excludes": ["/runs/", "/.git/", "*.pkl"]} if CHECKOUT else None)
    else:  # this machine's Ray workers import the trial from where this package is
        path = os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))
        ray.init(num_cpus=args.num_cpus, include_dashboard=False, log_to_driver=False,
                 runtime_env={"env_vars": {"PYTHONPATH": path}})
    space = {"task": tune.grid_search(args.tasks), "seed": tune.grid_search(args.seeds),
             "algo": tune.grid_search(args.algos), "out": str(out), "extra": args.extra}
    tuner = tune.Tuner(
        tune.with_resources(trial, {"cpu": args.cpus_per_trial}),
        param_space=space,
        run_config=tune.RunConfig(name="sweep", storage_path=str(out / "ray"), verbose=1,
                                  failure_config=tune.FailureConfig(max_failures=args.retries)),
    )
    results = tuner.fit()
    ray.shutdown()

    groups, failed = defaultdict(list), []
    for r in results:
        c = r.config
        folder = run_dir(out, c["task"], c["algo"], c["seed"])
        if r.error is not None or not r.metrics or "evaluation" not in r.metrics:
            failed.append((c, r.error))
            continue
        run = json.loads(r.metrics["evaluation"])
        if not (folder / "evaluation.json").exists():  # the trial ran on a node that does not share OUT
            folder.mkdir(parents=True, exist_ok=True)
            (folder / "evaluation.json").write_text(json.dumps(run, indent=1))
        groups[(run["task"], run.get("algo", "ppo"))].append(run)
    if groups:
        print(table(groups))
    for c, error in failed:
        print(f"failed after {args.retries + 1} attempt(s): {c['task']} {c['algo']} seed {c['seed']} "
              f"({run_dir(out, c['task'], c['algo'], c['seed'])}): {str(error).strip()}", file=sys.stderr)
    print(f"{sum(len(g) for g in groups.values())} of {len(results)} trials done; run folders in {out}",
          file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
