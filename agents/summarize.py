"""Results table over training runs: ``python -m agents.summarize runs/*/evaluation.json [--ship]``.

Prints one markdown row per task: PPO's success rate, time and length ratios (mean and spread over seeds),
training steps and wall time, with the tracker beside it. ``--ship`` copies each task's best run (highest
success rate, then lowest time ratio) to ``agents/pretrained/TASK.zip`` with its env options in TASK.json.
"""

from __future__ import annotations

import json
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

ORDER = ["O-A", "O-B", "O-C", "O-A-B-C-O"]


def ship(runs: dict) -> None:
    import shutil

    target = Path(__file__).parent / "pretrained"
    target.mkdir(exist_ok=True)
    for task, rs in runs.items():
        def key(r):
            p = next(e for e in r["evaluations"] if e["agent"] == "ppo")
            ratio = p["time_ratio_mean"] if np.isfinite(p["time_ratio_mean"]) else np.inf
            return (-p["success_rate"], ratio)

        best = min(rs, key=key)
        model = Path(best["model"])
        shutil.copyfile(model, target / f"{task}.zip")
        config = json.loads((model.parent / "config.json").read_text())
        (target / f"{task}.json").write_text(json.dumps({"env_kwargs": config["env_kwargs"], "seed": best["seed"],
                                                         "timesteps": best["timesteps"]}, indent=1))
        print(f"shipped {task}: {model} (seed {best['seed']})", file=sys.stderr)


def main(argv=None) -> int:
    args = list(argv if argv is not None else sys.argv[1:])
    do_ship = "--ship" in args
    files = [Path(f) for f in args if f != "--ship"]
    runs = defaultdict(list)
    for f in files:
        runs[json.loads(f.read_text())["task"]].append(json.loads(f.read_text()))
    print("| task | seeds | PPO success | PPO time ratio | PPO length ratio | PPO min clearance | tracker time ratio | steps | wall time (min) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for task in sorted(runs, key=lambda t: ORDER.index(t) if t in ORDER else 99):
        rs = runs[task]
        ppo = [next(e for e in r["evaluations"] if e["agent"] == "ppo") for r in rs]
        trk = [e for r in rs for e in r["evaluations"] if e["agent"] == "tracker"]
        succ = np.array([p["success_rate"] for p in ppo])
        tr = np.array([p["time_ratio_mean"] for p in ppo])
        lr = np.array([p["length_ratio_mean"] for p in ppo])

        def ms(a, fmt="{:.4f}"):
            a = a[np.isfinite(a)]
            if not len(a):
                return "-"
            return (fmt + " ± " + fmt).format(a.mean(), a.std()) if len(a) > 1 else fmt.format(a[0])

        print(
            f"| {task} | {len(rs)} | {ms(succ * 100, '{:.0f}')}% | {ms(tr)} | {ms(lr)} | "
            f"{min(p['min_clearance'] for p in ppo):.3f} | {trk[0]['time_ratio_mean']:.4f} | "
            f"{int(np.mean([r['timesteps'] for r in rs])):,} | {np.mean([r['wall_time_s'] for r in rs]) / 60:.1f} |"
            if trk else f"| {task} | {len(rs)} | {ms(succ * 100, '{:.0f}')}% | {ms(tr)} | {ms(lr)} | - | - | - | - |"
        )
    if do_ship:
        ship(runs)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
