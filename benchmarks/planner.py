"""Planner speed and accuracy figures: ``python benchmarks/planner.py [--skip-fastest-tour]``.

Prints the graph build time, one shortest query, one start-heading query, the smooth tour, fastest O-A and
the fastest tour, and distance-to-go throughput with the grid field's measured error.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import numpy as np

from sweeper_env.planner import Planner
from sweeper_env.planner.graph import TangentGraph
from sweeper_env.scene import default_scene


def timed(fn, repeat: int = 1):
    times, out = [], None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--skip-fastest-tour", action="store_true", help="skip the minute-long fastest tour")
    ap.add_argument("--spacing", type=float, default=4.0, help="distance-field grid spacing")
    args = ap.parse_args()
    scene = default_scene()
    o, a, b, c = (scene.point(k) for k in "OABC")
    build, _ = timed(lambda: TangentGraph(scene), 5)
    print(f"scene graph build            {build * 1e3:9.2f} ms")
    planner = Planner(scene)
    t, p = timed(lambda: planner.shortest(o, c), 50)
    print(f"shortest query O-C           {t * 1e3:9.2f} ms   (length {p.length:.2f})")
    t, p = timed(lambda: planner.shortest(o + 20, a, heading_rad=math.radians(90)), 50)
    print(f"start-heading query          {t * 1e3:9.2f} ms   (length {p.length:.2f})")
    t, p = timed(lambda: planner.tour([o, a, b, c, o]), 3)
    print(f"smooth tour O-A-B-C-O        {t:9.3f} s    (length {p.length:.2f})")
    t, p = timed(lambda: planner.fastest(o, a))
    print(f"fastest O-A                  {t:9.3f} s    (time {p.duration(scene.max_speed):.4f} s)")
    if not args.skip_fastest_tour:
        t, p = timed(lambda: planner.fastest_tour([o, a, b, c, o]))
        print(f"fastest tour O-A-B-C-O       {t:9.3f} s    (time {p.duration(scene.max_speed):.4f} s)")
    t, exact = timed(lambda: planner.goal_distances(c))
    rng = np.random.default_rng(0)
    pts = rng.uniform(0, 800, (20000, 2))
    pts = pts[scene.clearance_at(pts) >= scene.clearance][:5000]
    t_exact, ref = timed(lambda: exact(pts))
    print(f"exact distance-to-go         {t_exact / len(pts) * 1e6:9.2f} us/point (vectorised, {len(pts)} points)")
    t, field = timed(lambda: planner.distance_field(c, spacing=args.spacing))
    print(f"distance field build         {t:9.3f} s    (spacing {args.spacing:g})")
    many = rng.uniform(0, 800, (1_000_000, 2))
    t, _ = timed(lambda: field(many), 3)
    print(f"field throughput             {1e-6 / t * 1e6:9.2f} M points/s")
    t, _ = timed(lambda: [field.at(x, y) for x, y in pts[:2000]], 3)
    print(f"field, one point             {t / 2000 * 1e6:9.2f} us")
    err = np.abs(field(pts) - ref)[np.isfinite(ref)]
    print(f"field error (legal points)   max {err.max():.3f}  p99 {np.percentile(err, 99):.3f}  mean {err.mean():.4f}")


if __name__ == "__main__":
    main()
