"""One episode among moving obstacles, as an animation (GIF) and a still (PNG), from the env's own renderer.

    python -m agents.moving_picture --agent tracker --index 9 --out docs/moving.gif

The episode is entry ``--index`` of a suite with movers (``moving-200`` by default); the still is the last
frame (the robot's trail, each mover where it was then, its trajectory and 10-unit margin).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from .evaluate import PRETRAINED, make_env, run_env_kwargs
from .registry import AGENTS, make_agent
from .suites import load, query_options


def record(agent: str, model, query: dict, env_kwargs: dict | None = None, every: int = 2) -> tuple[list, dict]:
    """Frames (every ``every`` steps, and the last) and the final info of one episode of ``agent``."""
    env = make_env("moving", None, render_mode="rgb_array", **(env_kwargs or {}))
    policy = make_agent(agent, model)
    obs, _ = env.reset(seed=0, options=query_options(query))
    policy.reset(env)
    frames = [env.render()]
    k = 0
    while True:
        obs, _, term, trunc, info = env.step(policy.act(obs, env))
        k += 1
        if term or trunc or k % every == 0:
            frames.append(env.render())
        if term or trunc:
            env.close()
            return frames, info


def save(frames: list, gif: Path, size: int = 360, fps: int = 12) -> Path:
    """The frames as a looping GIF of ``size`` pixels, and the last one as a PNG beside it."""
    from PIL import Image

    images = [Image.fromarray(np.asarray(f)).resize((size, size), Image.LANCZOS) for f in frames]
    images[0].save(gif, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0, optimize=True)
    still = gif.with_suffix(".png")
    Image.fromarray(np.asarray(frames[-1])).save(still)
    return still


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m agents.moving_picture", description=__doc__.split("\n")[0])
    ap.add_argument("--agent", default="tracker", choices=list(AGENTS))
    group = ap.add_mutually_exclusive_group()
    group.add_argument("--model", type=Path)
    group.add_argument("--pretrained", action="store_true", help="agents/pretrained/moving.zip")
    ap.add_argument("--queries", default="moving-200")
    ap.add_argument("--index", type=int, default=0)
    ap.add_argument("--every", type=int, default=2, help="a frame every N steps")
    ap.add_argument("--out", type=Path, default=Path("docs/moving.gif"))
    args = ap.parse_args(argv)
    if args.out.suffix != ".gif":
        ap.error(f"--out must be a .gif file (the still goes beside it as .png), got {args.out}")
    queries = load(args.queries)
    if not 0 <= args.index < len(queries) or "movers" not in queries[args.index]:
        ap.error(f"--index must pick an entry with movers of {args.queries} (0-{len(queries) - 1})")
    model = PRETRAINED / "moving.zip" if args.pretrained else args.model
    if AGENTS[args.agent].learned and model is None:
        ap.error(f"--agent {args.agent} needs --model or --pretrained")
    kwargs = run_env_kwargs(model) if model is not None else {}
    kwargs = {k: v for k, v in kwargs.items() if k not in ("task", "start_heading")}
    frames, info = record(args.agent, model, queries[args.index], kwargs, args.every)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    still = save(frames, args.out)
    print(f"{args.out} ({len(frames)} frames) and {still}: {info['cause']}, {info['path_time']:.1f} s, baseline "
          f"{info['baseline_time']:.1f} s, static optimum {info['static_optimal_time']:.1f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
