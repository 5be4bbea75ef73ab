"""Fixed query suites: seeded (start, heading, goal) episodes every agent is judged on, each with a path.

    python -m agents.suites --episodes 200 --seed 2026 --out agents/suites/random-200.json

A suite is a JSON list of ``{"start": [x, y], "heading": rad, "goal": [x, y]}``, drawn from the random
task's own distribution (``SweeperEnv(task="random")``: legal points at least 50 apart, a heading whose
first 10 units are legal), keeping only queries the planner finds a path for, so that every episode has
an exact optimum to be measured against.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from sweeper_env.env import SweeperEnv
from sweeper_env.planner import PlanningError, planner_for

SUITES = Path(__file__).parent / "suites"


def draw(episodes: int, seed: int, **env_kwargs) -> list[dict]:
    """``episodes`` seeded random-task queries that have a legal path."""
    env = SweeperEnv(task="random", **env_kwargs)
    planner = planner_for(env.scene)
    out, k = [], 0
    while len(out) < episodes:
        points, heading, _ = env.draw_episode(seed=seed + k)
        k += 1
        try:
            planner.shortest(points[0], points[1], heading)
        except PlanningError:
            continue  # the 1 drawn heading in 1,000 with no legal path: no yardstick
        out.append({"start": [float(v) for v in points[0]], "heading": float(heading),
                    "goal": [float(v) for v in points[1]]})
    return out


def shipped() -> list[str]:
    """The names of the suites shipped with the package (``random-200``, ...)."""
    return sorted(p.stem for p in SUITES.glob("*.json"))


def resolve(name_or_path: str | Path) -> Path:
    """A suite file: ``name_or_path`` itself if it is a file, else the shipped suite of that name; a
    ValueError naming the shipped ones if neither."""
    path = Path(name_or_path)
    if path.is_file():
        return path
    shipped_file = SUITES / f"{path.name.removesuffix('.json')}.json"
    if path.parent == Path(".") and shipped_file.is_file():
        return shipped_file
    raise ValueError(f"query file {name_or_path}: no such file, nor a shipped suite (shipped: {', '.join(shipped())})")


def load(path: str | Path) -> list[dict]:
    """A query file's episodes (or a shipped suite's, by name), each checked to be {"start": [x, y],
    "heading": rad, "goal": [x, y]}."""
    path = resolve(path)
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ValueError(f"query file {path}: cannot be read as JSON ({exc})") from None
    if not isinstance(data, list) or not data:
        raise ValueError(f"query file {path}: expected a non-empty JSON list of queries")
    for i, q in enumerate(data):
        if not isinstance(q, dict) or set(q) - {"start", "heading", "goal"} or not {"start", "goal"} <= set(q):
            raise ValueError(f"query file {path}: entry {i} must be {{'start': [x, y], 'heading': rad, 'goal': [x, y]}}"
                             f" ('heading' optional), got {q!r}")
    return data


def validate(queries: list[dict], source, scene=None) -> list[dict]:
    """``queries`` (as :func:`load` returns them) checked before any episode runs: legal start and goal
    points, a finite heading where given, and a legal path from each start pose; a ValueError naming the
    file, the entry and the problem otherwise."""
    import math

    from sweeper_env.scene import default_scene

    scene = scene or default_scene()
    planner = planner_for(scene)
    for i, q in enumerate(queries):
        where = f"query file {source}: entry {i}"
        try:
            start = scene.check_point(q["start"], "start")
            goal = scene.check_point(q["goal"], "goal")
        except ValueError as exc:
            raise ValueError(f"{where}: {exc}") from None
        heading = q.get("heading")
        if heading is not None and (isinstance(heading, bool) or not isinstance(heading, (int, float)) or not math.isfinite(heading)):
            raise ValueError(f"{where}: heading must be a finite number of radians, got {heading!r}")
        try:
            planner.shortest(start, goal, heading)
        except PlanningError as exc:
            raise ValueError(f"{where}: no legal path ({exc})") from None
    return queries


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m agents.suites", description=__doc__.split("\n")[0])
    ap.add_argument("--episodes", type=int, default=200)
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)
    if args.episodes < 1:
        ap.error("--episodes must be at least 1")
    rows = [json.dumps({"start": [round(v, 6) for v in q["start"]], "heading": round(q["heading"], 9),
                        "goal": [round(v, 6) for v in q["goal"]]}) for q in draw(args.episodes, args.seed)]
    args.out.write_text("[\n " + ",\n ".join(rows) + "\n]\n")  # one query a line
    print(f"wrote {args.episodes} queries to {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
