"""A grid of held-out scenes, each with an agent's trajectory over the episode's exact fastest path.

    python -m agents.scene_grid --agent ppo --pretrained --out docs/scenes_grid.png

The episodes are the first ``--rows x --cols`` of a suite on drawn scenes (``scenes-200`` by default: scene
seeds the training never draws); each panel names its scene seed, the outcome and the time ratio.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .evaluate import PRETRAINED, make_env, run_env_kwargs
from .registry import AGENTS, make_agent
from .rollout import rollout
from .suites import load, on_drawn_scenes, query_options, validate
from sweeper_env.files import PICTURE_SUFFIXES, output_file
from sweeper_env.planner.path import Path as PlannerPath


def grid(agent: str, model, queries: list[dict], task: str, filename: Path, rows: int = 3, cols: int = 3,
         env_kwargs: dict | None = None) -> list[dict]:
    """Draw ``rows x cols`` episodes of ``queries``; returns their final infos."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from sweeper_env.planner.plot import draw_scene

    env = make_env(task, None, **(env_kwargs or {}))
    policy = make_agent(agent, model)
    fig, axes = plt.subplots(rows, cols, figsize=(3.4 * cols, 3.4 * rows))
    infos = []
    for ax, query in zip(axes.ravel(), queries[: rows * cols]):
        info, trail = rollout(env, policy, 0, query_options(query))
        base = env.unwrapped
        draw_scene(ax, base.scene)
        best = PlannerPath.from_dicts(base.optimum["pieces"]).sample(1.0)
        ax.plot(best[:, 0], best[:, 1], color="black", lw=2.2, alpha=0.45)
        colour = AGENTS[agent].colour if agent in AGENTS else "tab:blue"
        ax.plot(trail[:, 0], trail[:, 1], color=colour, lw=1.2)
        ax.plot(*base.episode.start, "o", color="tab:green", ms=4)
        ax.plot(*base.episode.goal, "*", color="tab:red", ms=8)
        outcome = f"{info['time_ratio']:.3f} x optimum" if info["is_success"] else str(info["cause"])
        ax.set_title(f"scene {query['scene_seed']}: {outcome}", fontsize=8)
        ax.set_xticks([])
        ax.set_yticks([])
        infos.append(info)
    env.close()
    fig.suptitle(f"{agent} on held-out scenes (black: the exact fastest path)", fontsize=10)
    fig.tight_layout()
    fig.savefig(filename, dpi=100)
    plt.close(fig)
    return infos


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m agents.scene_grid", description=__doc__.split("\n")[0])
    ap.add_argument("--agent", choices=list(AGENTS), required=True)
    src = ap.add_mutually_exclusive_group()
    src.add_argument("--model", type=Path, help="a trained model .zip")
    src.add_argument("--pretrained", action="store_true", help="the shipped scenes generalist (agents/pretrained/scenes.zip)")
    ap.add_argument("--queries", default="scenes-200", help="a suite on drawn scenes (default: scenes-200)")
    ap.add_argument("--task", default="scenes", help="the task of drawn scenes the suite is on (default: scenes)")
    ap.add_argument("--rows", type=int, default=3)
    ap.add_argument("--cols", type=int, default=3)
    ap.add_argument("--out", required=True, help="the picture (PNG, SVG or PDF)")
    args = ap.parse_args(argv)
    try:
        output_file(args.out, "--out", PICTURE_SUFFIXES)
        queries = load(args.queries)
        if not on_drawn_scenes(queries):
            raise ValueError(f"{args.queries} is on one scene; the grid draws episodes on drawn scenes")
        validate(queries[: args.rows * args.cols], args.queries)
    except ValueError as exc:
        ap.error(str(exc))
    model = None
    if AGENTS[args.agent].learned:
        model = PRETRAINED / "scenes.zip" if args.pretrained else args.model
        if model is None or not Path(model).exists():
            ap.error(f"--agent {args.agent} needs --model PATH or --pretrained (which needs {PRETRAINED / 'scenes.zip'})")
    kwargs = run_env_kwargs(model) if model is not None else {}
    infos = grid(args.agent, model, queries, args.task, Path(args.out), args.rows, args.cols, kwargs)
    wins = sum(bool(i["is_success"]) for i in infos)
    print(f"wrote {args.out}: {wins} of {len(infos)} episodes reached the goal", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
