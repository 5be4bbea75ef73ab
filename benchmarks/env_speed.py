"""Environment speed: ``python benchmarks/env_speed.py [--steps N]``.

Prints steps per second of SweeperEnv (flat and dict observations, single and vectorised) beside
CartPole-v1 and a bare Pymunk loop doing the same queries as a step (a space step, a clearance query and
the lidar's ray casts one at a time), all measured in this run, with their ratios; and the share of a step
spent on reward shaping.
"""

from __future__ import annotations

import argparse
import math
import time

import gymnasium as gym
import numpy as np
import pymunk

import sweeper_env  # noqa: F401  (registers the environment)
from sweeper_env.env import SweeperEnv
from sweeper_env.scene import default_scene
from sweeper_env.world import World


def actions(n: int) -> np.ndarray:
    rng = np.random.default_rng(0)
    a = rng.uniform(-1, 1, (n, 2)).astype(np.float32)
    a[:, 0] = 0.2  # slow enough to stay legal for a while: long episodes, few resets
    a[:, 1] *= 0.3
    return a


def run_env(env, n: int, acts=None) -> float:
    env.reset(seed=0)
    acts = actions(n) if acts is None else acts
    t = time.perf_counter()
    for a in acts:
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
    return n / (time.perf_counter() - t)


def run_vector(make, n_envs: int, n: int) -> float:
    venv = gym.vector.SyncVectorEnv([make] * n_envs)
    venv.reset(seed=0)
    acts = actions(n)
    t = time.perf_counter()
    for a in acts:
        venv.step(np.repeat(a[None], n_envs, 0))
    rate = n * n_envs / (time.perf_counter() - t)
    venv.close()
    return rate


def bare_pymunk(n: int, n_rays: int) -> float:
    """A Pymunk space of the scene; per step: space.step, one nearest-point query, n_rays ray casts."""
    world = World(default_scene())
    space = world.space
    everything = pymunk.ShapeFilter()
    offsets = np.linspace(-math.pi, math.pi, n_rays, endpoint=False).tolist()
    x, y, h = 40.0, 20.0, 1.2
    t = time.perf_counter()
    for i in range(n):
        space.step(0.5)
        space.point_query_nearest((x, y), 1e4, everything)
        for o in offsets:
            a = h + o
            space.segment_query_first((x, y), (x + 200 * math.cos(a), y + 200 * math.sin(a)), 0.0, everything)
        x += 0.01
    return n / (time.perf_counter() - t)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=5000)
    args = ap.parse_args()
    n = args.steps
    bare = bare_pymunk(n, 32)
    cart = run_env(gym.make("CartPole-v1"), n, [i % 2 for i in range(n)])
    rows = [("bare Pymunk loop (32 rays)", bare), ("CartPole-v1", cart)]
    for mode in ("flat", "dict"):
        rows.append((f"Sweeper-v0 {mode}", run_env(SweeperEnv(obs_mode=mode), n)))
    rows.append(("Sweeper-v0 flat, no shaping", run_env(SweeperEnv(shaping=0.0), n)))
    rows.append(("Sweeper-v0 flat x4 SyncVectorEnv", run_vector(lambda: SweeperEnv(), 4, n // 4)))
    rows.append(("Sweeper-v0 dict x4 SyncVectorEnv", run_vector(lambda: SweeperEnv(obs_mode="dict"), 4, n // 4)))
    rows.append(("Sweeper-v0 random task (exact shaping)", run_env(SweeperEnv(task="random"), n)))
    print(f"{'':36} {'steps/s':>10} {'us/step':>9} {'x bare':>7}")
    for name, rate in rows:
        print(f"{name:36} {rate:10.0f} {1e6 / rate:9.1f} {bare / rate:7.2f}")
    env = SweeperEnv()
    env.reset(seed=0)
    pts = np.random.default_rng(1).uniform(0, 800, (5000, 2))
    t = time.perf_counter()
    for x, y in pts:
        env.episode.distance_to_go.at(x, y, 0)
    shaping_us = (time.perf_counter() - t) / len(pts) * 1e6
    step_us = 1e6 / rows[2][1]
    print(f"reward shaping: {shaping_us:.2f} us a step = {100 * shaping_us / step_us:.1f}% of a flat step")
    lidar = World(default_scene())
    t = time.perf_counter()
    for x, y in pts[:2000]:
        lidar.lidar(x, y, 0.3, 32, 200.0, 2 * math.pi)
    batched = (time.perf_counter() - t) / 2000 * 1e6
    t = time.perf_counter()
    for x, y in pts[:2000]:
        lidar.lidar_pymunk(x, y, 0.3, 32, 200.0, 2 * math.pi)
    one_by_one = (time.perf_counter() - t) / 2000 * 1e6
    print(f"lidar, 32 rays: batched numpy {batched:.1f} us, Pymunk ray by ray {one_by_one:.1f} us")


if __name__ == "__main__":
    main()
