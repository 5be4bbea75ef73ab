"""Planner speed and accuracy figures: ``python benchmarks/planner.py [--queries N] [--spacing H] [--scaling-only]``.

Prints, beside the figures of the planner before the any-query rewrite (commit 5043b48, measured on this
machine), the graph build, shortest and start-heading queries, the smooth tour, the fastest paths of the
paper's tasks and the tour with their times, fastest paths on seeded random queries (with and without a
start heading) and the README table from a cold start, each twice: as the machine is, and with a second
process loading it (fastest paths in a loop, with its BLAS threads as they come: a user's training, say;
the planner pins its own to one). Then distance-to-go throughput with the grid field's measured error. Then the planner build and one shortest query by obstacle count: the default scene's 12,
and seeded random scenes of 50, 200 and 1,000 (beside the build before broad-phase culling, commit 04a5e5c).
Nothing here reads the optimum cache.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import subprocess
import sys
import time

import numpy as np

from sweeper_env.planner import Planner, PlanningError
from sweeper_env.planner.graph import TangentGraph
from sweeper_env.scene import default_scene, random_scene

#: Figures of the planner before the rewrite (commit 5043b48, this machine), printed for comparison.
BEFORE = {
    "fastest O-A": "0.685 s", "fastest O-B": "~25 s", "fastest O-C": "~25 s", "fastest tour": "48.9 s",
    "random median": "14 s", "random max": "87 s", "random errors": "3 of 20", "table": "226 s",
}
#: Planner build and shortest query by obstacle count before broad-phase culling (commit 04a5e5c, this machine);
#: at 1,000 obstacles it was still building after 300 s.
BEFORE_SCALING = {12: ("6.5 ms", "2.0 ms"), 50: ("0.22 s", "7.7 ms"), 200: ("20.6 s", "71 ms"), 1000: ("> 300 s", "")}


def timed(fn, repeat: int = 1):
    times, out = [], None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), out


def random_queries(scene, n: int, seed: int = 0):
    """``n`` seeded (start, goal, heading) triples: legal points, every other one with a random heading."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        a, b = rng.uniform(scene.bounds[:2], scene.bounds[2:], (2, 2))
        if scene.clearance_at(np.array([a, b])).min() < scene.clearance or np.hypot(*(a - b)) < 1e-6:
            continue
        out.append((a, b, None if len(out) % 2 == 0 else float(rng.uniform(-math.pi, math.pi))))
    return out


def row(name: str, value: str, before: str = "") -> None:
    print(f"{name:<34} {value:>26}   {before}")


def scaling() -> None:
    """Planner build and one seeded shortest query by obstacle count: the default scene, then random scenes."""
    print(f"\n{'':<34} {'now':>26}   before (04a5e5c)")
    for n, before in BEFORE_SCALING.items():
        scene = default_scene() if n == 12 else random_scene(n)
        build, planner = timed(lambda: Planner(scene), 5 if n <= 50 else 1)
        row(f"planner build, {n} obstacles", f"{build * 1e3:.1f} ms" if build < 1 else f"{build:.2f} s", before[0])
        (start, goal, _), = random_queries(scene, 1)
        t, p = timed(lambda: planner.shortest(start, goal), 5)
        row("  one shortest query", f"{t * 1e3:.1f} ms ({p.length:.2f})", before[1])


def optimiser_rows(planner, scene, queries) -> list[tuple[str, str, str]]:
    """(name, figure, before) of the rows the optimiser decides: the paper's fastest paths, the tour, the random
    queries and the README table from a cold process."""
    o, a, b, c = (scene.point(k) for k in "OABC")
    out = []
    for name, goal in (("O-A", a), ("O-B", b), ("O-C", c)):
        t, p = timed(lambda: planner.fastest(o, goal), 3)
        out.append((f"fastest {name}", f"{t * 1e3:.1f} ms ({p.duration(scene.max_speed):.4f} s)", BEFORE[f"fastest {name}"]))
    t, p = timed(lambda: planner.fastest_tour([o, a, b, c, o]), 3)
    out.append(("fastest tour O-A-B-C-O", f"{t:.3f} s ({p.duration(scene.max_speed):.4f} s)", BEFORE["fastest tour"]))
    times, errors = {False: [], True: []}, 0
    for start, goal, heading in queries:
        t0 = time.perf_counter()
        try:
            planner.fastest(start, goal, heading)
        except PlanningError:
            errors += 1  # no legal path leaves that heading (facing a wall or a margin up close)
        times[heading is not None].append(time.perf_counter() - t0)
    every = np.array(times[False] + times[True]) * 1e3
    out.append((f"fastest, {len(queries)} random queries", f"median {np.median(every):.1f} ms", BEFORE["random median"]))
    out.append(("", f"p90 {np.percentile(every, 90):.1f} ms", ""))
    out.append(("", f"worst {every.max():.1f} ms", BEFORE["random max"]))
    for with_heading in (False, True):
        ms = np.array(times[with_heading]) * 1e3
        out.append((f"  {'with' if with_heading else 'without'} a start heading",
                    f"median {np.median(ms):.1f}, worst {ms.max():.1f} ms", ""))
    out.append(("  no legal path (PlanningError)", f"{errors} of {len(queries)}", BEFORE["random errors"] + " raised a crash"))
    env = {**os.environ, "SWEEPER_ENV_CACHE": ""}
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "sweeper_env.planner"], check=True, capture_output=True, env=env)
    out.append(("README table, cold process", f"{time.perf_counter() - t0:.2f} s", BEFORE["table"]))
    return out


def spin() -> None:
    """Load the machine as a user's process would: fastest paths in a loop, BLAS threads as they come."""
    scene = default_scene()
    planner = Planner(scene)
    queries = random_queries(scene, 50, seed=99)
    while True:
        for start, goal, heading in queries:
            try:
                planner.fastest(start, goal, heading)
            except PlanningError:
                pass


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--queries", type=int, default=200, help="seeded random fastest-path queries")
    ap.add_argument("--spacing", type=float, default=4.0, help="distance-field grid spacing")
    ap.add_argument("--scaling-only", action="store_true", help="only the build and query by obstacle count")
    ap.add_argument("--spin", action="store_true", help=argparse.SUPPRESS)  # the loading process
    args = ap.parse_args()
    if args.spin:
        spin()
        return
    if args.scaling_only:
        scaling()
        return
    scene = default_scene()
    o, a, b, c = (scene.point(k) for k in "OABC")
    print(f"{'':<34} {'now':>26}   before (5043b48)")
    build, _ = timed(lambda: TangentGraph(scene), 5)
    row("scene graph build", f"{build * 1e3:.2f} ms")
    planner = Planner(scene)
    t, p = timed(lambda: planner.shortest(o, c), 50)
    row("shortest query O-C", f"{t * 1e3:.2f} ms ({p.length:.2f})")
    t, p = timed(lambda: planner.shortest(o + 20, a, heading_rad=math.radians(90)), 50)
    row("start-heading query", f"{t * 1e3:.2f} ms ({p.length:.2f})")
    t, p = timed(lambda: planner.tour([o, a, b, c, o]), 3)
    row("smooth tour O-A-B-C-O", f"{t:.3f} s ({p.length:.2f})")

    # The optimiser's rows twice: as the machine is, then with a second process loading it (a user's
    # training, say). The planner pins its BLAS to one thread itself; the loader does not.
    queries = random_queries(scene, args.queries)
    quiet = optimiser_rows(planner, scene, queries)
    loader = subprocess.Popen([sys.executable, __file__, "--spin"], stdout=subprocess.DEVNULL)
    try:
        time.sleep(2.0)  # its imports and planner build first
        loaded = optimiser_rows(planner, scene, queries)
    finally:
        loader.kill()
        loader.wait()
    print(f"\n{'':<34} {'as the machine is':>26}   {'with a second process loading it':>34}   before (5043b48)")
    for (name, value, before), (_, busy, _) in zip(quiet, loaded):
        print(f"{name:<34} {value:>26}   {busy:>34}   {before}")

    t, exact = timed(lambda: planner.goal_distances(c))
    rng = np.random.default_rng(0)
    pts = rng.uniform(0, 800, (20000, 2))
    pts = pts[scene.clearance_at(pts) >= scene.clearance][:5000]
    t_exact, ref = timed(lambda: exact(pts))
    print()
    row("exact distance-to-go", f"{t_exact / len(pts) * 1e6:.2f} us/point")
    t, field = timed(lambda: planner.distance_field(c, spacing=args.spacing), 20)
    row(f"potential for a new goal (h={args.spacing:g})", f"{t * 1e3:.2f} ms")
    many = rng.uniform(0, 800, (1_000_000, 2))
    t, _ = timed(lambda: field(many))
    row("  first 1M points (fills the grid)", f"{t:.2f} s")
    t, _ = timed(lambda: field(many), 3)
    row("  then, throughput", f"{1e-6 / t * 1e6:.2f} M points/s")
    t, _ = timed(lambda: [field.at(x, y) for x, y in pts[:2000]], 3)
    row("  one point", f"{t / 2000 * 1e6:.2f} us")
    err = np.abs(field(pts) - ref)[np.isfinite(ref)]
    row("  error (legal points)", f"max {err.max():.3f} p99 {np.percentile(err, 99):.3f}")
    scaling()


if __name__ == "__main__":
    main()
