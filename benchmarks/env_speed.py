"""Environment speed at training scale: ``python benchmarks/env_speed.py [--quick] [--plot docs/env_speed.png]``.

The workload is the one training meets: the random task (random start, heading and goal) with
``speed_limiter=True`` and uniform random actions, so episodes are short (about 160 steps) and resets
count. Every figure is measured in this run beside a bare Pymunk loop doing a step's queries (a space step,
a nearest-point query and 32 rays cast one at a time), and printed as steps/s and as a multiple of that
loop:

- the single env (flat and dict observations), a fixed task (O-A) for comparison, and CartPole-v1;
- Gymnasium's SyncVectorEnv of 8 single envs, and the native vector env (``vectorization_mode=
  "vector_entry_point"``) at N = 1, 8, 64, 256 and 1024, with the process's peak memory at N = 1024;
- the cost of a reset (single env, and per sub-env of a batched vector reset);
- the cold start: ``gym.make`` plus the first ``reset()`` of every task in a fresh process with an empty
  optimum cache (numba's compiled code cached, as after the first run on a machine);
- the lidar (32 rays, one robot and 1024 at once) with the numba kernels and with numpy
  (``SWEEPER_ENV_NUMBA=0``), and the native vector env at N = 256 with numpy, in a subprocess.

Numbers are for the machine it runs on; the README quotes a run on the 2-core development machine.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import pymunk

import sweeper_env  # noqa: F401  (registers the environments)
from sweeper_env import kernels
from sweeper_env.env import SweeperEnv
from sweeper_env.env.episode import Cause
from sweeper_env.env.vector import SweeperVectorEnv
from sweeper_env.planner import planner_for
from sweeper_env.scene import default_scene
from sweeper_env.tasks import TASKS
from sweeper_env.world import World

RANDOM = {"task": "random", "speed_limiter": True}
SIZES = (1, 8, 64, 256, 1024)


def bare_pymunk(n: int, n_rays: int = 32) -> float:
    """Steps/s of a Pymunk space of the scene doing per step: space.step, one nearest-point query and
    ``n_rays`` ray casts."""
    space = World(default_scene()).space
    everything = pymunk.ShapeFilter()
    offsets = np.linspace(-math.pi, math.pi, n_rays, endpoint=False).tolist()
    x, y, h = 40.0, 20.0, 1.2
    t = time.perf_counter()
    for _ in range(n):
        space.step(0.5)
        space.point_query_nearest((x, y), 1e4, everything)
        for o in offsets:
            a = h + o
            space.segment_query_first((x, y), (x + 200 * math.cos(a), y + 200 * math.sin(a)), 0.0, everything)
        x += 0.01
    return n / (time.perf_counter() - t)


def single_stepper(env, seed: int = 0):
    """A function that steps ``env`` k more uniform random steps (resetting at each episode's end) and returns
    their steps/s; and a dict counting the steps and episodes so far."""
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    count = {"steps": 0, "episodes": 0}

    def run(k: int) -> float:
        acts = rng.uniform(-1, 1, (k, 2)).astype(np.float32)
        t = time.perf_counter()
        for a in acts:
            _, _, term, trunc, _ = env.step(a)
            if term or trunc:
                env.reset()
                count["episodes"] += 1
        count["steps"] += k
        return k / (time.perf_counter() - t)

    return run, count


def vector_stepper(venv, warm: int, seed: int = 0):
    """A function that steps ``venv`` k more batched uniform random steps and returns the sub-env steps/s (after
    ``warm`` steps to warm up)."""
    n = venv.num_envs
    rng = np.random.default_rng(seed)
    venv.reset(seed=seed)
    for _ in range(warm):
        venv.step(rng.uniform(-1, 1, (n, 2)).astype(np.float32))

    def run(k: int) -> float:
        acts = rng.uniform(-1, 1, (k, n, 2)).astype(np.float32)
        t = time.perf_counter()
        for a in acts:
            venv.step(a)
        return k * n / (time.perf_counter() - t)

    return run


def run_single(env, n: int, seed: int = 0) -> tuple[float, float]:
    """(steps/s, mean episode length) of ``n`` uniform random steps, resetting at each episode's end."""
    run, count = single_stepper(env, seed)
    return run(n), n / max(count["episodes"], 1)


def run_vector(venv, steps: int, seed: int = 0) -> float:
    """Sub-env steps/s of ``steps`` batched uniform random steps (after a quarter as many to warm up)."""
    return vector_stepper(venv, max(steps // 4, 5), seed)(steps)


def paired(run, steps: int, rounds: int, bare_steps: int) -> tuple[float, float, float]:
    """(median steps/s, median bare-loop steps/s, median of their ratios) over ``rounds`` rounds of a bare loop
    of ``bare_steps`` then ``steps`` of ``run``: each ratio compares two runs a second apart, so a host whose
    speed changes from one minute to the next (this one's halves and doubles) still gives the multiple."""
    rates, bares = [], []
    for _ in range(rounds):
        bares.append(bare_pymunk(bare_steps))
        rates.append(run(steps))
    ratios = [r / b for r, b in zip(rates, bares)]
    return float(np.median(rates)), float(np.median(bares)), float(np.median(ratios))


def run_cartpole(n: int) -> float:
    env = gym.make("CartPole-v1")
    env.reset(seed=0)
    t = time.perf_counter()
    for i in range(n):
        _, _, term, trunc, _ = env.step(i % 2)
        if term or trunc:
            env.reset()
    return n / (time.perf_counter() - t)


def peak_rss_mb() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    return math.nan


def reset_costs(n: int = 2000) -> tuple[float, float, float, float]:
    """(us per single-env reset seeded, and unseeded as a training run's resets are; us per sub-env of a
    batched reset of 1024, seeded and unseeded) on the random task."""
    env = SweeperEnv(**RANDOM)
    env.reset(seed=0)
    t = time.perf_counter()
    for k in range(n):
        env.reset(seed=k + 1)
    single = (time.perf_counter() - t) / n * 1e6
    t = time.perf_counter()
    for _ in range(n):
        env.reset()
    unseeded = (time.perf_counter() - t) / n * 1e6
    venv = SweeperVectorEnv(1024, **RANDOM)
    venv.reset(seed=0)
    t = time.perf_counter()
    for k in range(5):
        venv.reset(seed=k + 1)
    batched = (time.perf_counter() - t) / (5 * 1024) * 1e6
    t = time.perf_counter()
    for _ in range(5):
        venv.reset()
    batched_unseeded = (time.perf_counter() - t) / (5 * 1024) * 1e6
    return single, unseeded, batched, batched_unseeded


COLD = """
import sys, time
import gymnasium as gym
import sweeper_env
t = time.perf_counter()
env = gym.make(sys.argv[1])
env.reset(seed=0)
print(time.perf_counter() - t)
"""


def cold_start(env_id: str) -> float:
    """Seconds of gym.make + the first reset in a fresh process with an empty optimum cache."""
    with tempfile.TemporaryDirectory() as cache:
        out = subprocess.run([sys.executable, "-c", COLD, env_id], env={**os.environ, "SWEEPER_ENV_CACHE": cache},
                             capture_output=True, text=True, check=True)
    return float(out.stdout.split()[-1])


def lidar_us(robots: int, repeat: int) -> float:
    """Microseconds per robot of a 32-ray lidar of ``robots`` robots at once."""
    world = World(default_scene())
    rng = np.random.default_rng(1)
    x, y, h = rng.uniform(0, 800, robots), rng.uniform(0, 800, robots), rng.uniform(-math.pi, math.pi, robots)
    outside = np.zeros(robots, bool)
    world.lidars(x, y, h, 32, 200.0, 2 * math.pi, outside)  # compile / warm
    t = time.perf_counter()
    for _ in range(repeat):
        world.lidars(x, y, h, 32, 200.0, 2 * math.pi, outside)
    return (time.perf_counter() - t) / (repeat * robots) * 1e6


NUMPY = """
import json, sys
sys.path.insert(0, sys.argv[1])
import env_speed as b
from sweeper_env.env.vector import SweeperVectorEnv
assert not b.kernels.AVAILABLE
print(json.dumps({"lidar_1": b.lidar_us(1, 2000), "lidar_1024": b.lidar_us(1024, 20),
                  "vector_256": b.run_vector(SweeperVectorEnv(256, **b.RANDOM), int(sys.argv[2]))}))
"""


def record_tracker(episodes: int, seed: int = 7000) -> list[tuple[int, list]]:
    """The tracker's actions on ``episodes`` random-task episodes it wins, by seed: a policy that succeeds."""
    from sweeper_agents.tracker import Tracker  # the agents package, installed

    env, tracker, out, k = SweeperEnv(**RANDOM), Tracker(), [], seed
    while len(out) < episodes:
        obs, _ = env.reset(seed=k)
        tracker.reset(env)
        actions = []
        while True:
            actions.append(tracker.act(obs, env).tolist())
            obs, _, term, trunc, info = env.step(actions[-1])
            if term or trunc:
                break
        if info["cause"] == Cause.GOAL:
            out.append((k, actions))
        k += 1
    return out


REPLAY = """
import json, sys, time
import numpy as np
sys.path.insert(0, sys.argv[1])
import env_speed as b
from sweeper_env.env import SweeperEnv
from sweeper_env.env.episode import Cause
episodes = json.load(open(sys.argv[2]))
chunks = int(sys.argv[4])
envs = {"random": SweeperEnv(**b.RANDOM)}
envs.update({kind: SweeperEnv(**b.RANDOM, optimal_time=kind) for kind in ("fastest", "shortest")})
# as in the main process: the departures grid filled first, as a training run's is after its first seconds (a
# policy that wins crosses more of it than random actions do, and would pay for the filling in this run alone)
grid = envs["random"].core.sampler.departures
grid.ensure(np.arange(grid.shape[0] * grid.shape[1]))
b.run_single(envs["random"], 500)  # warm
# a training run's yardstick worker is up after its first seconds: start it and let it answer one query (of
# another episode: the replayed ones' optima are all still to compute)
from sweeper_env.env import optimum, yardstick
worker = yardstick.worker()
if worker is not None:
    points, heading, _ = envs["fastest"].draw_episode(seed=10 ** 6)
    ok, _ = worker.take(worker.submit(envs["fastest"].scene, *optimum.rounded(points, heading)), queued=True)
    assert ok
spent = dict.fromkeys(("random", "fastest", "shortest"), 0.0)
steps = dict.fromkeys(spent, 0)
wins = dict.fromkeys(("fastest", "shortest"), 0)
# in rounds (random actions, then each optimum on a slice of the episodes), so that a drift of the host's
# speed during the run weighs on every row alike; "shortest" (which asks the worker nothing) goes between the
# random actions and "fastest", so that a random episode's request the worker started before the episode
# failed does not hold up the first replayed ones (a round's artefact: one policy's episodes are alike)
for part in np.array_split(np.arange(len(episodes)), chunks):
    n = int(sys.argv[3]) // chunks
    rate, _ = b.run_single(envs["random"], n, seed=len(part))
    spent["random"] += n / rate
    steps["random"] += n
    for kind in ("shortest", "fastest"):
        env = envs[kind]
        t = time.perf_counter()
        for k in part:
            seed, actions = episodes[k]
            env.reset(seed=seed)
            for a in actions:
                _, _, term, trunc, info = env.step(a)
            steps[kind] += len(actions)
            wins[kind] += info["cause"] == 1 and info["time_ratio"] > 0  # Cause.GOAL, judged against its optimum
        spent[kind] += time.perf_counter() - t
for kind, won in wins.items():
    assert won == len(episodes), f"{kind}: {won} of {len(episodes)} replayed episodes won"
out = {kind: steps[kind] / spent[kind] for kind in spent}
out["steps"] = steps["fastest"] / len(episodes)
print(json.dumps(out))
"""


def replay_costs(episodes: list, n: int, chunks: int = 4) -> dict:
    """Steps/s of the tracker's recorded wins replayed (optimum: fastest, and shortest) beside random actions,
    in a fresh process with an empty optimum cache: what a policy that succeeds pays for its yardstick. The
    three are run in ``chunks`` rounds, each on a slice of the episodes."""
    with tempfile.TemporaryDirectory() as cache:
        file = Path(cache) / "episodes.json"
        file.write_text(json.dumps(episodes))
        run = subprocess.run([sys.executable, "-c", REPLAY, str(Path(__file__).parent), str(file), str(n), str(chunks)],
                             env={**os.environ, "SWEEPER_ENV_CACHE": str(Path(cache) / "optima")},
                             capture_output=True, text=True, check=True)
    return json.loads(run.stdout)


MEMORY = """
import sys, numpy as np, gymnasium as gym
sys.path.insert(0, sys.argv[1])
import env_speed as b
venv = gym.make_vec("sweeper_env/SweeperRandom-v0", num_envs=int(sys.argv[2]), vectorization_mode="vector_entry_point")
b.run_vector(venv, int(sys.argv[3]))
print(b.peak_rss_mb())
"""


def vector_memory_mb(n: int, steps: int) -> float:
    """Peak memory (MB) of a fresh process that makes and steps a native vector env of ``n`` sub-envs."""
    run = subprocess.run([sys.executable, "-c", MEMORY, str(Path(__file__).parent), str(n), str(steps)],
                         capture_output=True, text=True, check=True)
    return float(run.stdout.split()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer steps (noisier figures)")
    ap.add_argument("--plot", type=Path, help="draw steps/s against N into this PNG")
    ap.add_argument("--json", type=Path, help="write the figures here")
    args = ap.parse_args(argv)
    scale = 0.2 if args.quick else 1.0
    n = int(20000 * scale)
    # The departures grid behind the random task's potentials fills on demand; a training run fills it in
    # its first seconds, so fill it before timing.
    grid = planner_for(default_scene()).departures(8.0)
    t = time.perf_counter()
    grid.ensure(np.arange(grid.shape[0] * grid.shape[1]))
    fill = time.perf_counter() - t

    rounds = 10 if not args.quick else 5
    bare_steps = int(3000 * scale)
    bares: list[float] = []

    def beside_bare(measure):
        """(what ``measure()`` returns, the bare loop's rate around it: the mean of a run just before and one just
        after)."""
        before = bare_pymunk(bare_steps)
        out = measure()
        after = bare_pymunk(bare_steps)
        bares.extend([before, after])
        return out, (before + after) / 2

    rows: list[tuple[str, float, float, str]] = []  # (name, steps/s, multiple of the bare loop, note)

    def single_row(name: str, env, note=lambda count: "") -> float:
        run, count = single_stepper(env)
        rate, bare_rate, ratio = paired(run, max(n // rounds, 100), rounds, max(bare_steps // rounds, 50))
        bares.append(bare_rate)
        rows.append((name, rate, ratio, note(count)))
        return rate, ratio, count["steps"] / max(count["episodes"], 1)

    def length(count) -> str:
        return f"episodes {count['steps'] / max(count['episodes'], 1):.0f} steps"

    rate, single_x, episode_steps = single_row("single env, random task (flat)", SweeperEnv(**RANDOM), length)
    single_row("single env, random task (dict)", SweeperEnv(**RANDOM, obs_mode="dict"))
    fixed, fixed_x, _ = single_row("single env, O-A (fixed task)", SweeperEnv(task="O-A", speed_limiter=True), length)
    cartpole, b = beside_bare(lambda: run_cartpole(n))
    rows.append(("CartPole-v1", cartpole, cartpole / b, "reference"))
    sync = gym.vector.SyncVectorEnv([lambda: SweeperEnv(**RANDOM)] * 8)
    sync_rate, b = beside_bare(lambda: run_vector(sync, max(int(n / 8), 50)))
    rows.append(("SyncVectorEnv x8 of single envs", sync_rate, sync_rate / b, ""))
    vector, vector_x = {}, {}
    for size in SIZES:
        venv = gym.make_vec("sweeper_env/SweeperRandom-v0", num_envs=size, vectorization_mode="vector_entry_point")
        steps = max(int(4 * n / size), 30)
        run = vector_stepper(venv, max(steps // 4, 5))
        vector[size], bare_rate, vector_x[size] = paired(run, max(steps // rounds, 3), rounds,
                                                         max(bare_steps // rounds, 50))
        bares.append(bare_rate)
        venv.close()
        rows.append((f"native vector env, N = {size}", vector[size], vector_x[size], ""))
    bare = float(np.median(bares))
    peak = vector_memory_mb(1024, max(int(4 * n / 1024), 30))
    replay = replay_costs(record_tracker(int(80 * scale) or 8), n, chunks=4 if args.quick else 10)

    print(f"workload: random task, speed_limiter=True, uniform random actions; numba kernels: "
          f"{'on' if kernels.AVAILABLE else 'off'}")
    print(f"{'':34} {'steps/s':>10} {'us/step':>9} {'x bare':>7}  (each row: the median of {rounds} rounds, each "
          f"round a bare loop then the row; x bare is the median of the rounds' ratios)")
    print(f"{'bare Pymunk loop (32 rays), median':34} {bare:10.0f} {1e6 / bare:9.1f} {1.0:7.2f}  "
          f"medians of the rows' bare loops: {min(bares):.0f}-{max(bares):.0f} steps/s")
    for name, r, x, note in rows:
        print(f"{name:34} {r:10.0f} {1e6 / r:9.1f} {x:7.2f}  {note}")
    print(f"{'tracker wins replayed, fastest optimum':34} {replay['fastest']:10.0f} {1e6 / replay['fastest']:9.1f} "
          f"{replay['fastest'] / bare:7.2f}  {replay['fastest'] / replay['random']:.2f}x random actions there "
          f"(episodes {replay['steps']:.0f} steps)")
    print(f"{'tracker wins replayed, shortest':34} {replay['shortest']:10.0f} {1e6 / replay['shortest']:9.1f} "
          f"{replay['shortest'] / bare:7.2f}  {replay['shortest'] / replay['random']:.2f}x random actions there")
    print(f"native vector env N = 1 / single env: {vector_x[1] / single_x:.2f}x (their multiples of the bare loop)")
    print(f"random-task step / fixed-task step: {fixed_x / single_x:.2f}x the time")
    print(f"peak memory of a process stepping N = 1024: {peak:.0f} MB")
    (single_reset, unseeded_reset, batched_reset, batched_unseeded), bare_reset = beside_bare(reset_costs)
    print(f"reset, random task: single env {single_reset:.0f} us ({unseeded_reset:.0f} unseeded); per sub-env of a "
          f"batched reset of 1024: {batched_reset:.0f} us ({batched_unseeded:.0f} unseeded); the bare loop ran "
          f"{bare_reset:.0f} steps/s beside them, so a single reset costs {single_reset * bare_reset / 1e6:.1f} bare "
          f"steps and a batched one {batched_reset * bare_reset / 1e6:.1f}")
    print(f"departures grid fill (once per scene and process, before timing): {fill:.1f} s")
    colds = {task.env_id: cold_start(task.env_id) for task in TASKS.values()}
    print("cold start, gym.make + first reset, empty optimum cache: "
          + ", ".join(f"{k.split('/')[1]} {v:.2f} s" for k, v in colds.items()))
    lidar = {"lidar_1": lidar_us(1, 2000), "lidar_1024": lidar_us(1024, 20)}
    env = {**os.environ, "SWEEPER_ENV_NUMBA": "0"}
    numpy = json.loads(subprocess.run([sys.executable, "-c", NUMPY, str(Path(__file__).parent), str(max(int(4 * n / 256), 30))],
                                      env=env, capture_output=True, text=True, check=True).stdout)
    print(f"lidar of 32 rays, us per robot: numba {lidar['lidar_1']:.1f} (1 robot), {lidar['lidar_1024']:.2f} "
          f"(1024 at once); numpy {numpy['lidar_1']:.1f}, {numpy['lidar_1024']:.2f}")
    print(f"native vector env N = 256 with numpy kernels: {numpy['vector_256']:.0f} steps/s "
          f"({numpy['vector_256'] / bare:.2f}x bare) against {vector[256]:.0f} with numba")
    figures = {"bare": bare, "bare_runs": bares, "rows": {name: r for name, r, _, _ in rows},
               "x_bare": {name: x for name, _, x, _ in rows}, "vector": vector, "peak_mb": peak, "replay": replay,
               "reset_us": single_reset, "reset_unseeded_us": unseeded_reset, "batched_reset_us": batched_reset,
               "batched_reset_unseeded_us": batched_unseeded, "bare_beside_resets": bare_reset, "cold_s": colds, "lidar": lidar,
               "numpy": numpy, "episode_steps": episode_steps, "fill_s": fill}
    if args.json:
        args.json.write_text(json.dumps(figures, indent=1))
    if args.plot:
        plot(args.plot, bare, vector, rate)
    return 0


def plot(file: Path, bare: float, vector: dict, single: float) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sizes = sorted(vector)
    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    ax.plot(sizes, [vector[s] for s in sizes], "o-", color="tab:blue", label="native vector env")
    ax.axhline(bare, color="black", lw=1, label="bare Pymunk loop")
    ax.axhline(single, color="tab:orange", lw=1, ls="--", label="single env")
    for k, style in ((5, ":"), (10, "-.")):
        ax.axhline(k * bare, color="gray", lw=1, ls=style, label=f"{k}x bare")
    ax.set_xscale("log", base=2)
    ax.set_yscale("log")
    ax.set_xlabel("sub-envs N")
    ax.set_ylabel("steps/s (all sub-envs)")
    ax.set_title("Random task, speed limiter, uniform random actions")
    ax.legend(fontsize=8)
    fig.tight_layout()
    file.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(file, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    raise SystemExit(main())
