"""Fixed query suites: seeded (start, heading, goal) episodes every agent is judged on, each with a path.

    python -m agents.suites --episodes 200 --seed 2026 --out agents/suites/random-200.json

    python -m agents.suites --task scenes --scene-seed 1000000 --episodes 200 --seed 2026 --out agents/suites/scenes-200.json

A suite is a JSON list of ``{"start": [x, y], "heading": rad, "goal": [x, y]}`` (on drawn scenes, each entry
also names its ``scene_seed``; an entry may name a scene file instead, ``"scene": "path.json"`` relative to
the query file), drawn from the random task's own distribution (``SweeperEnv(task="random")``: legal points at least 50 apart, a heading whose
first 10 units are legal), keeping only queries the planner finds a path for, so that every episode has
an exact optimum to be measured against.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from sweeper_env.env import SweeperEnv
from sweeper_env.planner import PlanningError, planner_for
from sweeper_env.scene import HELD_OUT_SEED, load_scene
from sweeper_env.tasks import TASKS

SUITES = Path(__file__).parent / "suites"
#: What a query may hold.
QUERY_KEYS = ("scene_seed", "scene", "start", "heading", "goal", "movers")


def draw(episodes: int, seed: int, task: str = "random", scene_seed: int | None = None, **env_kwargs) -> list[dict]:
    """``episodes`` seeded random-task queries that have a legal path; for a task of drawn scenes
    (``"scenes"``, ``"scenes-dense"``) query k is on the scene of seed ``scene_seed + k``, which it names."""
    env = SweeperEnv(task=task, **env_kwargs)
    drawn = env.config.scenes is not None
    if drawn and scene_seed is None:
        raise ValueError(f"task {task!r} draws its scenes: give the first scene seed (--scene-seed)")
    out, k = [], 0
    while len(out) < episodes:
        options = {"scene_seed": scene_seed + len(out)} if drawn else None
        drawn_episode = env.draw_episode(seed=seed + k, options=options)
        points, heading, _ = drawn_episode
        k += 1
        try:
            planner_for(env.unwrapped.scene).shortest(points[0], points[1], heading)
        except PlanningError:
            continue  # the 1 drawn heading in 1,000 with no legal path: no yardstick
        query = {**(options or {}), "start": [float(v) for v in points[0]], "heading": float(heading),
                 "goal": [float(v) for v in points[1]]}
        if env.config.has_movers:  # each entry spells its movers out: the suite does not depend on the sampler
            query["movers"] = [m.to_dict() for m in drawn_episode.movers]
        out.append(query)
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
        if not isinstance(q, dict) or set(q) - set(QUERY_KEYS) or not {"start", "goal"} <= set(q):
            raise ValueError(f"query file {path}: entry {i} must be {{'start': [x, y], 'heading': rad, 'goal': [x, y]}}"
                             f" ('heading' optional; 'scene_seed' for a scene of a distribution), got {q!r}")
        seed = q.get("scene_seed")
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or seed < 0):
            raise ValueError(f"query file {path}: entry {i}: scene_seed must be a whole number >= 0, got {seed!r}")
        if "scene" in q:
            if seed is not None or not isinstance(q["scene"], str):
                raise ValueError(f"query file {path}: entry {i}: 'scene' is a scene file's path (relative to the query "
                                 f"file), in place of a scene_seed, got {q['scene']!r}")
            data[i] = q = {**q, "scene": str((path.parent / q["scene"]).resolve())}
            try:
                load_scene(q["scene"])
            except ValueError as exc:
                raise ValueError(f"query file {path}: entry {i}: {exc}") from None
    drawn = {"scene_seed" in q for q in data}
    if len(drawn) > 1:
        raise ValueError(f"query file {path}: some entries name a scene_seed and some do not; a suite is on one "
                         f"scene or on drawn scenes throughout")
    return data


def on_drawn_scenes(queries: list[dict]) -> bool:
    """Whether ``queries`` (as :func:`load` returns them) are episodes on drawn scenes (each names its seed)."""
    return "scene_seed" in queries[0]


def query_options(query: dict) -> dict:
    """A query as the reset options of its episode."""
    return {key: (int(v) if key == "scene_seed" else float(v) if key == "heading" else v if key in ("scene", "movers")
                  else np.asarray(v, float)) for key, v in query.items()}


def validate(queries: list[dict], source, scene=None, scenes="random") -> list[dict]:
    """``queries`` (as :func:`load` returns them) checked before any episode runs: legal start and goal
    points, a finite heading where given, and a legal path from each start pose, on ``scene`` (the CUMCM-2012
    one by default) or, for an entry that names a ``scene_seed``, on that scene of the distribution ``scenes``;
    a ValueError naming the file, the entry and the problem otherwise."""
    import math

    from sweeper_env.scene import default_scene, scene_distribution

    fixed = scene or default_scene()
    for i, q in enumerate(queries):
        where = f"query file {source}: entry {i}"
        scene = (scene_distribution(scenes).draw(q["scene_seed"]) if "scene_seed" in q else
                 load_scene(q["scene"]) if "scene" in q else fixed)
        planner = planner_for(scene)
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
        if "movers" in q:
            from sweeper_env.scene.movers import check_movers

            try:
                check_movers(q["movers"], scene.bounds)
            except ValueError as exc:
                raise ValueError(f"{where}: {exc}") from None
    return queries


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m agents.suites", description=__doc__.split("\n")[0])
    ap.add_argument("--episodes", type=int, default=200)
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--task", default="random", choices=[name for name, t in TASKS.items() if t.random])
    ap.add_argument("--scene-seed", type=int, help="the first scene seed, for a task of drawn scenes (held-out "
                    f"seeds are {HELD_OUT_SEED:,} and above)")
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)
    if args.episodes < 1:
        ap.error("--episodes must be at least 1")
    try:
        queries = draw(args.episodes, args.seed, args.task, args.scene_seed)
    except ValueError as exc:
        ap.error(str(exc))
    rows = [json.dumps({**({"scene_seed": q["scene_seed"]} if "scene_seed" in q else {}),
                        "start": [round(v, 6) for v in q["start"]], "heading": round(q["heading"], 9),
                        "goal": [round(v, 6) for v in q["goal"]], **({"movers": q["movers"]} if "movers" in q else {})})
            for q in queries]
    args.out.write_text("[\n " + ",\n ".join(rows) + "\n]\n")  # one query a line
    print(f"wrote {args.episodes} queries to {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
