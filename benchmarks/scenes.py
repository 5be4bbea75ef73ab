"""What a new scene per episode costs: ``python benchmarks/scenes.py [--resets 100] [--steps 20000] [--json FILE]``.

Printed beside the fixed-scene rows of the same run (the CUMCM-2012 scene's random task, ``SweeperRandom-v0``)
and the bare Pymunk loop of ``benchmarks/env_speed.py``:

- a reset that draws a new scene, ``SweeperScenes-v0`` and ``SweeperScenesDense-v0``: median, 90th percentile
  and worst over ``--resets`` fresh scene seeds (each reset builds the scene, its Pymunk world, the planner's
  tangent graph, the potential's grid and the episode's potential, and sends the yardstick to its worker);
  the same split into those parts; a reset that replays the scene it is on (``scene_seed`` option); and a
  fixed-scene reset;
- steps/s of uniform random actions (speed limiter on), the time of ``step()`` alone and with the resets
  the episodes end in, on drawn scenes and on the fixed scene;
- a good policy's workload (``--good``): the tracker's recorded actions on new scenes replayed in a fresh
  process, every success judged against its exact fastest time, beside the random actions' rate.

Numbers are for the machine it runs on, under whatever else it is running; say which when quoting them.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import sweeper_env  # noqa: F401  (registers the ids)
from sweeper_env.env.config import EnvConfig
from sweeper_env.env.core import SweeperCore

sys.path.insert(0, str(Path(__file__).parent))
from env_speed import bare_pymunk  # noqa: E402

#: Scene seeds the benchmark draws (far from the training and held-out suites' seeds: nothing cached).
FIRST_SEED = 7_000_000


def stats(ms: list[float]) -> dict:
    a = np.asarray(ms)
    return {"median_ms": float(np.median(a)), "p90_ms": float(np.percentile(a, 90)), "max_ms": float(a.max()), "n": len(a)}


def new_scene_resets(env_id: str, n: int, first: int) -> dict:
    """Resets of ``env_id``, each on a scene seed not drawn before."""
    env = gym.make(env_id)
    env.reset(seed=0, options={"scene_seed": first - 1})  # the worker and compiled code started
    ms = []
    for k in range(n):
        t = time.perf_counter()
        env.reset(seed=k, options={"scene_seed": first + k})
        ms.append((time.perf_counter() - t) * 1e3)
    replay = []
    for k in range(n):
        t = time.perf_counter()
        env.reset(seed=k, options={"scene_seed": first + n - 1})
        replay.append((time.perf_counter() - t) * 1e3)
    env.close()
    return {"new_scene": stats(ms), "same_scene": stats(replay)}


def parts(name: str, n: int, first: int) -> dict:
    """A new scene's reset split: the scene, the core (world, planner graph, grid), the episode."""
    cfg = EnvConfig(task="scenes", scene=name, speed_limiter=True, route_hint=True)
    rng = np.random.default_rng(0)
    out = {"scene": [], "core": [], "episode": []}
    for k in range(n):
        t0 = time.perf_counter()
        scene = cfg.scenes.draw(first + k)
        t1 = time.perf_counter()
        core = SweeperCore(cfg.for_scene(scene), 1)
        t2 = time.perf_counter()
        core.start([0], [core.sampler.draw(rng)])
        t3 = time.perf_counter()
        for key, v in zip(out, (t1 - t0, t2 - t1, t3 - t2)):
            out[key].append(v * 1e3)
    return {key: float(np.median(v)) for key, v in out.items()}


def fixed_resets(n: int) -> dict:
    env = gym.make("sweeper_env/SweeperRandom-v0")
    env.reset(seed=0)
    ms = []
    for k in range(n):
        t = time.perf_counter()
        env.reset(seed=k + 1)
        ms.append((time.perf_counter() - t) * 1e3)
    return stats(ms)


def steps(env_id: str, n: int, seed: int = 0) -> dict:
    """Steps/s of ``n`` uniform random steps: of ``step()`` alone, and with the resets between episodes."""
    env = gym.make(env_id)
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1, 1, (n, 2)).astype(np.float32)
    env.reset(seed=seed)
    stepping = resetting = 0.0
    episodes = 0
    for a in actions:
        t = time.perf_counter()
        _, _, term, trunc, _ = env.step(a)
        t1 = time.perf_counter()
        stepping += t1 - t
        if term or trunc:
            env.reset()
            resetting += time.perf_counter() - t1
            episodes += 1
    env.close()
    return {"steps_per_s": n / stepping, "with_resets_per_s": n / (stepping + resetting),
            "episode_steps": n / max(episodes, 1)}


_REPLAY = """
import json, sys, time
import gymnasium as gym, numpy as np
import sweeper_env
episodes = json.load(open(sys.argv[1]))
env = gym.make("sweeper_env/SweeperScenes-v0")
env.reset(seed=0, options={"scene_seed": 1})
steps, wins, t = 0, 0, time.perf_counter()
for ep in episodes:
    env.reset(seed=ep["seed"], options={"scene_seed": ep["scene_seed"]})
    for a in ep["actions"]:
        _, _, term, trunc, info = env.step(np.asarray(a, np.float32))
        steps += 1
        if term or trunc:
            break
    wins += bool(info["is_success"]) and info["time_ratio"] > 0
print(json.dumps({"steps_per_s": steps / (time.perf_counter() - t), "judged_successes": wins, "episodes": len(episodes)}))
"""


def good_policy(n: int, first: int) -> dict:
    """A good policy's workload: the tracker's actions on ``n`` new scenes, recorded here, then replayed in a
    fresh process (nothing cached) with resets, each success judged against its exact fastest time
    (``optimal_time="fastest"``, the yardstick a drawn scene's episode pays for)."""
    import subprocess
    import tempfile

    from sweeper_agents.registry import make_agent  # the agents package, installed

    env, tracker = gym.make("sweeper_env/SweeperScenes-v0"), make_agent("tracker")
    episodes = []
    for k in range(n):
        obs, _ = env.reset(seed=k, options={"scene_seed": first + k})
        tracker.reset(env)
        actions = []
        while True:
            a = tracker.act(obs, env)
            actions.append([float(x) for x in a])
            obs, _, term, trunc, _ = env.step(a)
            if term or trunc:
                break
        episodes.append({"seed": k, "scene_seed": first + k, "actions": actions})
    with tempfile.NamedTemporaryFile("w", suffix=".json", delete=False) as f:
        json.dump(episodes, f)
    root = str(Path(__file__).resolve().parents[1])
    out = subprocess.run([sys.executable, "-c", _REPLAY, f.name], capture_output=True, text=True, check=True,
                         cwd=root).stdout
    Path(f.name).unlink()
    return json.loads(out.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--resets", type=int, default=100)
    ap.add_argument("--steps", type=int, default=20_000)
    ap.add_argument("--good", type=int, default=20, help="episodes of the tracker's replayed workload (0: none)")
    ap.add_argument("--json", type=Path, help="write the figures here")
    args = ap.parse_args(argv)
    bare = bare_pymunk(3000)
    out = {"bare_pymunk_steps_per_s": bare, "fixed_reset": fixed_resets(args.resets)}
    for k, (env_id, name) in enumerate((("sweeper_env/SweeperScenes-v0", "random"),
                                        ("sweeper_env/SweeperScenesDense-v0", "random-dense"))):
        first = FIRST_SEED + 1_000_000 * k
        out[env_id] = {**new_scene_resets(env_id, args.resets, first), "parts_median_ms": parts(name, args.resets // 2, first + 500_000)}
    out["steps"] = {env_id: steps(env_id, args.steps) for env_id in
                    ("sweeper_env/SweeperRandom-v0", "sweeper_env/SweeperScenes-v0", "sweeper_env/SweeperScenesDense-v0")}
    fixed = out["steps"]["sweeper_env/SweeperRandom-v0"]
    print(f"bare Pymunk loop: {bare:,.0f} steps/s")
    f = out["fixed_reset"]
    print(f"{'reset':<42} {'median':>8} {'p90':>8} {'worst':>8}  (ms)")
    print(f"{'fixed scene (SweeperRandom-v0)':<42} {f['median_ms']:8.2f} {f['p90_ms']:8.2f} {f['max_ms']:8.2f}")
    for env_id in ("sweeper_env/SweeperScenes-v0", "sweeper_env/SweeperScenesDense-v0"):
        r = out[env_id]
        short = env_id.split("/")[1]
        for label, key in (("new scene", "new_scene"), ("same scene again", "same_scene")):
            s = r[key]
            print(f"{short + ': ' + label:<42} {s['median_ms']:8.2f} {s['p90_ms']:8.2f} {s['max_ms']:8.2f}")
        p = r["parts_median_ms"]
        print(f"{'  of which (medians): scene, core, episode':<42} {p['scene']:8.2f} {p['core']:8.2f} {p['episode']:8.2f}")
    print(f"{'steps (random actions)':<42} {'step/s':>8} {'x fixed':>8} {'+resets':>8} {'x fixed':>8} {'ep len':>7}")
    for env_id, s in out["steps"].items():
        print(f"{env_id.split('/')[1]:<42} {s['steps_per_s']:8,.0f} {s['steps_per_s'] / fixed['steps_per_s']:8.2f} "
              f"{s['with_resets_per_s']:8,.0f} {s['with_resets_per_s'] / fixed['with_resets_per_s']:8.2f} "
              f"{s['episode_steps']:7.0f}")
    if args.good:
        out["good_policy"] = g = good_policy(args.good, FIRST_SEED + 3_000_000)
        random_rate = out["steps"]["sweeper_env/SweeperScenes-v0"]["with_resets_per_s"]
        print(f"{'tracker replayed, new scenes (+resets)':<42} {g['steps_per_s']:8,.0f} {'':>8} "
              f"{g['steps_per_s'] / random_rate:8.2f}x random  ({g['judged_successes']} of {g['episodes']} judged)")
    if args.json:
        args.json.write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
