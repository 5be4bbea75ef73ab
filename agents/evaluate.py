"""Evaluate an agent against the planner's optimum: ``python -m agents.evaluate --agent ppo --task O-A``.

Runs N episodes with a deterministic policy and reports success rate, mean time and length, their ratios to
the planner's fastest time and shortest length for the same start, the minimum clearance, and the counts
of collisions, rollovers and time-outs; ``--json`` writes them, ``--plot`` draws the trajectories over the
analytic path. Agent kinds come from :data:`agents.base.AGENTS`.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path as FilePath

import numpy as np

from .base import AGENTS, Agent, make_agent
from sweeper_env.tasks import TASKS

PRETRAINED = FilePath(__file__).parent / "pretrained"
CAUSES = ("collision", "rollover", "time_limit", "out_of_bounds")


def run_env_kwargs(model: FilePath) -> dict:
    """The env options a model was trained with: its run's config.json, or ``<model>.json`` beside it."""
    for cfg in (FilePath(model).with_suffix(".json"), FilePath(model).parent / "config.json"):
        if cfg.exists():
            kwargs = dict(json.loads(cfg.read_text()).get("env_kwargs", {}))
            kwargs.pop("task", None)
            return kwargs
    return {}


def make_env(task: str, start_heading=None, **kwargs):
    import gymnasium as gym

    import sweeper_env  # noqa: F401  (registers the environments)

    return gym.make("sweeper_env/Sweeper-v0", task=task, start_heading=start_heading, **kwargs)


def run_episodes(agent: Agent, env, episodes: int, seed: int = 0) -> tuple[list[dict], list[np.ndarray]]:
    """(final infos, trajectories) of ``episodes`` seeded episodes."""
    infos, trajectories = [], []
    for k in range(episodes):
        obs, _ = env.reset(seed=seed + k)
        agent.reset(env)
        while True:
            obs, _, term, trunc, info = env.step(agent.act(obs, env))
            if term or trunc:
                break
        infos.append(info)
        trajectories.append(np.array(env.unwrapped.trail))
    return infos, trajectories


def summarize(infos: list[dict], task: str, agent: str) -> dict:
    ok = [i for i in infos if i["is_success"]]

    def mean(key, rows):
        return float(np.mean([i[key] for i in rows])) if rows else math.nan

    summary = {
        "task": task, "agent": agent, "episodes": len(infos), "success_rate": len(ok) / len(infos),
        "time_mean": mean("path_time", ok), "length_mean": mean("path_length", ok),
        "time_ratio_mean": mean("time_ratio", ok), "length_ratio_mean": mean("length_ratio", ok),
        "optimal_time_mean": mean("optimal_time", infos), "optimal_length_mean": mean("optimal_length", infos),
        "min_clearance": float(min(i["min_clearance"] for i in infos)),
    }
    for cause, key in zip(CAUSES, ("collisions", "rollovers", "timeouts", "out_of_bounds")):
        summary[key] = sum(i["cause"] == cause for i in infos)
    return summary


def evaluate(agent: str, task: str, episodes: int, model=None, start_heading="default", seed: int = 0,
             env_kwargs: dict | None = None) -> tuple[dict, list[np.ndarray], object]:
    """Run the episodes; returns (summary dict, trajectories, (scene, optimum pieces) for the plot)."""
    heading = None if start_heading == "default" else start_heading
    env = make_env(task, heading, **(env_kwargs or {}))
    infos, trajectories = run_episodes(make_agent(agent, model), env, episodes, seed)
    base = env.unwrapped
    best = (base.scene, base.optimum["pieces"])
    env.close()
    return summarize(infos, task, agent), trajectories, best


def format_rows(rows: list[dict]) -> str:
    head = f"{'agent':<8} {'task':<10} {'eps':>4} {'success':>8} {'time':>8} {'t/opt':>7} {'length':>8} {'l/opt':>7} {'clear':>7} {'coll':>5} {'roll':>5} {'t-out':>5}"
    out = [head]
    for r in rows:
        out.append(
            f"{r['agent']:<8} {r['task']:<10} {r['episodes']:>4} {r['success_rate']:>8.0%} {r['time_mean']:>8.2f} "
            f"{r['time_ratio_mean']:>7.4f} {r['length_mean']:>8.2f} {r['length_ratio_mean']:>7.4f} "
            f"{r['min_clearance']:>7.3f} {r['collisions']:>5} {r['rollovers']:>5} {r['timeouts']:>5}"
        )
    return "\n".join(out)


def plot_trajectories(filename, optimum_info, runs: dict[str, list[np.ndarray]], title: str = "") -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from sweeper_env.planner.path import Path
    from sweeper_env.planner.plot import draw_scene

    scene, pieces = optimum_info
    fig, ax = plt.subplots(figsize=(7, 7))
    draw_scene(ax, scene)
    best = Path.from_dicts(pieces).sample(1.0)
    ax.plot(best[:, 0], best[:, 1], color="black", lw=2.5, alpha=0.5, label="planner: fastest")
    for name, trajs in runs.items():
        colour = AGENTS[name].colour if name in AGENTS else "tab:gray"
        for i, t in enumerate(trajs):
            ax.plot(t[:, 0], t[:, 1], color=colour, lw=1, alpha=0.6, label=name if i == 0 else None)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.set_title(title)
    fig.savefig(filename, dpi=110, bbox_inches="tight")
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m agents.evaluate", description=__doc__.split("\n")[0])
    ap.add_argument("--agent", choices=list(AGENTS), required=True)
    ap.add_argument("--task", default="O-A", choices=[t for t in TASKS if t != "random"])
    src = ap.add_mutually_exclusive_group()
    src.add_argument("--model", help="a trained model .zip (from train.py's run directory)")
    src.add_argument("--pretrained", action="store_true", help="the model shipped in agents/pretrained/")
    ap.add_argument("--episodes", type=int, default=50)
    ap.add_argument("--start-heading", default="default", choices=["default", "random"],
                    help="the fastest path's heading (default) or a seeded random legal heading per episode")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", help="write the summary here")
    ap.add_argument("--plot", help="draw the trajectories over the analytic path (PNG)")
    args = ap.parse_args(argv)
    model = None
    if AGENTS[args.agent].learned:
        if args.pretrained:
            model = PRETRAINED / f"{args.task}.zip"
            if not model.exists():
                print(f"error: no pretrained model for {args.task} in {PRETRAINED}", file=sys.stderr)
                return 2
        elif args.model:
            model = FilePath(args.model)
            if not model.exists():
                print(f"error: model {model} does not exist", file=sys.stderr)
                return 2
        else:
            print(f"error: --agent {args.agent} needs --model PATH or --pretrained", file=sys.stderr)
            return 2
    env_kwargs = run_env_kwargs(model) if model is not None else {}
    summary, trajs, best = evaluate(args.agent, args.task, args.episodes, model, args.start_heading, args.seed,
                                    env_kwargs)
    print(format_rows([summary]))
    if args.json:
        FilePath(args.json).write_text(json.dumps(summary, indent=1))
    if args.plot:
        plot_trajectories(args.plot, best, {args.agent: trajs}, f"{args.task}: {args.agent}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
