"""Results table over training runs: ``python -m agents.summarize runs/*/evaluation.json [--ship]``.

Prints one markdown row per task and learned agent kind: its success rate, time and length ratios (mean and
spread over seeds), training steps and wall time, with the expert (the tracker) beside it. ``--ship``
copies each (task, kind)'s best run (highest success rate, then lowest time ratio) to
``agents/pretrained/TASK.zip`` with its env options in TASK.json (a kind other than PPO gets
``TASK-KIND.zip``).
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from .registry import AGENTS
from sweeper_env.tasks import TASKS

PRETRAINED = Path(__file__).parent / "pretrained"


def learned_row(run: dict) -> dict:
    """The evaluation row of the run's trained agent (runs before --algo existed trained PPO)."""
    kind = run.get("algo", "ppo")
    return next(e for e in run["evaluations"] if e["agent"] == kind)


def expert_rows(run: dict) -> list[dict]:
    return [e for e in run["evaluations"] if e["agent"] in AGENTS and not AGENTS[e["agent"]].learned]


def _mean_spread(a: np.ndarray, fmt: str = "{:.4f}") -> str:
    a = a[np.isfinite(a)]
    if not len(a):
        return "-"
    return (fmt + " ± " + fmt).format(a.mean(), a.std()) if len(a) > 1 else fmt.format(a[0])


def table(groups: dict) -> str:
    lines = ["| task | agent | seeds | success | time ratio | length ratio | min clearance | expert time ratio | steps | wall time (min) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    order = list(TASKS)
    for (task, kind), runs in sorted(groups.items(), key=lambda kv: (order.index(kv[0][0]) if kv[0][0] in order else 99, kv[0][1])):
        rows = [learned_row(r) for r in runs]
        experts = [e for r in runs for e in expert_rows(r)]
        expert = f"{experts[0]['time_ratio_mean']:.4f}" if experts else "-"
        lines.append(
            f"| {task} | {kind} | {len(runs)} | {_mean_spread(np.array([p['success_rate'] for p in rows]) * 100, '{:.0f}')}% | "
            f"{_mean_spread(np.array([p['time_ratio_mean'] for p in rows]))} | "
            f"{_mean_spread(np.array([p['length_ratio_mean'] for p in rows]))} | "
            f"{min(p['min_clearance'] for p in rows):.3f} | {expert} | "
            f"{int(np.mean([r['timesteps'] for r in runs])):,} | {np.mean([r['wall_time_s'] for r in runs]) / 60:.1f} |"
        )
    return "\n".join(lines)


def ship(groups: dict, target: Path = PRETRAINED) -> None:
    target.mkdir(exist_ok=True)
    for (task, kind), runs in groups.items():
        def key(r):
            p = learned_row(r)
            ratio = p["time_ratio_mean"] if np.isfinite(p["time_ratio_mean"]) else np.inf
            return (-p["success_rate"], ratio)

        best = min(runs, key=key)
        model = Path(best["model"])
        stem = task if kind == "ppo" else f"{task}-{kind}"
        shutil.copyfile(model, target / f"{stem}.zip")
        config = json.loads((model.parent / "config.json").read_text())
        (target / f"{stem}.json").write_text(json.dumps({"env_kwargs": config["env_kwargs"], "seed": best["seed"],
                                                         "algo": kind, "timesteps": best["timesteps"]}, indent=1))
        print(f"shipped {task} ({kind}): {model} (seed {best['seed']})", file=sys.stderr)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m agents.summarize", description=__doc__.split("\n")[0])
    ap.add_argument("files", nargs="+", type=Path, help="evaluation.json files of training runs")
    ap.add_argument("--ship", action="store_true", help="copy each task's best run to agents/pretrained/")
    args = ap.parse_args(argv)
    groups = defaultdict(list)
    for f in args.files:
        try:
            run = json.loads(f.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            ap.error(f"{f}: not a readable evaluation.json ({exc})")
        if not isinstance(run, dict) or "evaluations" not in run:
            ap.error(f"{f} is not a train.py evaluation.json (it has no 'evaluations'; an agents.evaluate summary?)")
        groups[(run["task"], run.get("algo", "ppo"))].append(run)
    print(table(groups))
    if args.ship:
        ship(groups)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
