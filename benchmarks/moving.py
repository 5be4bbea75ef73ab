"""What moving obstacles cost: ``python benchmarks/moving.py [--steps 10000] [--baselines 40] [--good 10] [--json FILE]``.

Printed beside the static rows of the same run (``SweeperRandom-v0``, the same scene and task without movers)
and the bare Pymunk loop of ``benchmarks/env_speed.py``:

- steps/s of uniform random actions (speed limiter on) with three movers (``SweeperMoving-v0``, the baseline
  off: the step's own cost), with the ``movers`` and ``lidar_rate`` parts on, and in the vector env (N = 16);
- the baseline planner: its time per episode (the static routes and the speed profiles) over the first
  ``--baselines`` episodes of ``moving-200``, median, 90th percentile and worst;
- a good policy's workload (``--good``): the tracker's recorded actions on episodes of ``moving-200``, replayed in
  a fresh process, each end judged against the static optimum and the baseline (``mover_baseline=True``, as
  evaluation runs it) and without the baseline (as training runs it).

Numbers are for the machine it runs on, under whatever else it is running; say which when quoting them.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import sweeper_env  # noqa: F401  (registers the ids)

sys.path.insert(0, str(Path(__file__).parent))
from env_speed import bare_pymunk  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def stats(values: list[float]) -> dict:
    a = np.asarray(values)
    return {"median": float(np.median(a)), "p90": float(np.percentile(a, 90)), "max": float(a.max()), "n": len(a)}


def steps(env_id: str, n: int, seed: int = 0, **kwargs) -> dict:
    """Steps/s of ``n`` uniform random steps, with the resets between episodes."""
    env = gym.make(env_id, **kwargs)
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1, 1, (n, 2)).astype(np.float32)
    env.reset(seed=seed)
    t = time.perf_counter()
    episodes = 0
    for a in actions:
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
            episodes += 1
    rate = n / (time.perf_counter() - t)
    env.close()
    return {"steps_per_s": rate, "episode_steps": n / max(episodes, 1)}


def vector_steps(task: str, n_envs: int, n: int, **kwargs) -> dict:
    """Robot-steps/s of the vector env (autoreset) under uniform random actions."""
    from sweeper_env.env.vector import SweeperVectorEnv

    env = SweeperVectorEnv(num_envs=n_envs, task=task, speed_limiter=True, route_hint=True, **kwargs)
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    rounds = max(1, n // n_envs)
    t = time.perf_counter()
    for _ in range(rounds):
        env.step(rng.uniform(-1, 1, (n_envs, 2)).astype(np.float32))
    rate = rounds * n_envs / (time.perf_counter() - t)
    env.close()
    return {"steps_per_s": rate}


def baselines(count: int) -> dict:
    """The baseline planner's time per episode over the first ``count`` entries of moving-200."""
    from sweeper_agents.suites import load
    from sweeper_env.planner.moving import baseline, static_routes
    from sweeper_env.scene import default_scene
    from sweeper_env.scene.movers import check_movers

    scene = default_scene()
    routes_s, profile_s, waited = [], [], 0
    for q in load("moving-200")[:count]:
        points = [np.array(q["start"]), np.array(q["goal"])]
        t = time.perf_counter()
        routes = static_routes(scene, points, q["heading"], 3)
        t1 = time.perf_counter()
        plan = baseline(scene, points, q["heading"], check_movers(q["movers"], scene.bounds), 0.5, routes=routes)
        t2 = time.perf_counter()
        routes_s.append(t1 - t)
        profile_s.append(t2 - t1)
        waited += int(plan is not None and plan.time > routes[0].duration(5.0) + 0.5)
    return {"routes_s": stats(routes_s), "profiles_s": stats(profile_s), "slowed_by_movers": waited}


_REPLAY = """
import json, sys, time
import gymnasium as gym, numpy as np
import sweeper_env
episodes, baseline = json.load(open(sys.argv[1])), sys.argv[2] == "1"
env = gym.make("sweeper_env/SweeperMoving-v0", mover_baseline=baseline)
env.reset(seed=0)
steps, wins, t = 0, 0, time.perf_counter()
for ep in episodes:
    env.reset(seed=0, options=ep["options"])
    for a in ep["actions"]:
        _, _, term, trunc, info = env.step(np.asarray(a, np.float32))
        steps += 1
        if term or trunc:
            break
    wins += bool(info["is_success"]) and info["time_ratio_static"] > 0 and (not baseline or info["baseline_time"] > 0)
print(json.dumps({"steps_per_s": steps / (time.perf_counter() - t), "judged_successes": wins, "episodes": len(episodes)}))
"""


def good_policy(n: int) -> dict:
    """The tracker's actions on ``n`` episodes of moving-200, recorded here, replayed in fresh processes with
    and without the baseline at each episode's end."""
    from sweeper_agents.registry import make_agent
    from sweeper_agents.suites import load

    env, tracker = gym.make("sweeper_env/SweeperMoving-v0", mover_baseline=False), make_agent("tracker")
    episodes = []
    for q in load("moving-200")[:n]:
        options = {"start": q["start"], "goal": q["goal"], "heading": q["heading"], "movers": q["movers"]}
        obs, _ = env.reset(seed=0, options=options)
        tracker.reset(env)
        actions = []
        while True:
            a = tracker.act(obs, env)
            actions.append([float(x) for x in a])
            obs, _, term, trunc, _ = env.step(a)
            if term or trunc:
                break
        episodes.append({"options": options, "actions": actions})
    with tempfile.NamedTemporaryFile("w", suffix=".json", delete=False) as f:
        json.dump(episodes, f)
    out = {}
    for flag, key in (("0", "without_baseline"), ("1", "with_baseline")):
        text = subprocess.run([sys.executable, "-c", _REPLAY, f.name, flag], capture_output=True, text=True, check=True,
                              cwd=ROOT).stdout
        out[key] = json.loads(text.strip().splitlines()[-1])
    Path(f.name).unlink()
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=10_000)
    ap.add_argument("--baselines", type=int, default=40)
    ap.add_argument("--good", type=int, default=10, help="episodes of the tracker's replayed workload (0: none)")
    ap.add_argument("--json", type=Path, help="write the figures here")
    args = ap.parse_args(argv)
    bare = bare_pymunk(3000)
    out = {"bare_pymunk_steps_per_s": bare, "steps": {
        "SweeperRandom-v0": steps("sweeper_env/SweeperRandom-v0", args.steps),
        "SweeperMoving-v0": steps("sweeper_env/SweeperMoving-v0", args.steps, mover_baseline=False),
        "SweeperMoving-v0 + movers, lidar_rate parts": steps("sweeper_env/SweeperMoving-v0", args.steps, mover_baseline=False,
                                                             observe_movers=3, lidar_rate=True),
        "vector N=16, random": vector_steps("random", 16, args.steps),
        "vector N=16, moving": vector_steps("moving", 16, args.steps, mover_baseline=False),
    }}
    fixed = out["steps"]["SweeperRandom-v0"]["steps_per_s"]
    print(f"bare Pymunk loop: {bare:,.0f} steps/s")
    print(f"{'random actions (speed limiter on)':<46} {'steps/s':>9} {'x static':>9}")
    for name, s in out["steps"].items():
        base = out["steps"]["vector N=16, random"]["steps_per_s"] if name.startswith("vector") else fixed
        print(f"{name:<46} {s['steps_per_s']:9,.0f} {s['steps_per_s'] / base:9.2f}")
    if args.baselines:
        out["baseline"] = b = baselines(args.baselines)
        print(f"{'baseline planner per episode (s)':<46} {'median':>9} {'p90':>9} {'worst':>9}")
        for key, label in (("routes_s", "static routes (3)"), ("profiles_s", "speed profiles")):
            print(f"{'  ' + label:<46} {b[key]['median']:9.3f} {b[key]['p90']:9.3f} {b[key]['max']:9.3f}")
        print(f"  episodes the movers slowed: {b['slowed_by_movers']} of {args.baselines}")
    if args.good:
        out["good_policy"] = g = good_policy(args.good)
        moving = out["steps"]["SweeperMoving-v0"]["steps_per_s"]
        for key in ("without_baseline", "with_baseline"):
            print(f"{'tracker replayed, ' + key.replace('_', ' '):<46} {g[key]['steps_per_s']:9,.0f} "
                  f"{g[key]['steps_per_s'] / moving:9.2f}x random  ({g[key]['judged_successes']} of {g[key]['episodes']} judged)")
    if args.json:
        args.json.write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
