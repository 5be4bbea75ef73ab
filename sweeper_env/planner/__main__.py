"""Command line: ``python -m sweeper_env.planner`` prints the paper's tables, computed from the scene.

Examples::

    python -m sweeper_env.planner                       # O-A, O-B, O-C and O-A-B-C-O, shortest and fastest
    python -m sweeper_env.planner --from 20,20 --to 700,640 --heading 45
    python -m sweeper_env.planner --json --plot paths.png
"""

from __future__ import annotations

import argparse
import json
import math
import sys

import numpy as np

from sweeper_env.planner.core import Plan, Planner
from sweeper_env.files import PICTURE_SUFFIXES, output_file
from sweeper_env.tasks import PAPER_TASKS, task_points
from sweeper_env.scene import SceneError, default_scene, load_scene


KINDS = ("shortest", "fastest", "cornered")


def _xy(text: str) -> tuple[float, float]:
    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected X,Y, got {text!r}") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise argparse.ArgumentTypeError(f"expected two finite numbers X,Y, got {text!r}")
    return x, y


def _degrees(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a heading in degrees, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite heading in degrees, got {text!r}")
    return value


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m sweeper_env.planner", description=__doc__.split("\n")[0])
    p.add_argument("--scene", help="scene JSON file (default: the CUMCM-2012 scene)")
    p.add_argument("--from", dest="start", type=_xy, help="start point X,Y for a single query")
    p.add_argument("--to", dest="goal", type=_xy, help="goal point X,Y for a single query")
    p.add_argument("--heading", type=_degrees, help="start heading in degrees (counter-clockwise from +x)")
    p.add_argument("--tasks", help="comma-separated task ids (default: the paper's four); not with --from")
    p.add_argument("--kinds", default="shortest,fastest", help="comma-separated: shortest, fastest, cornered")
    p.add_argument("--json", action="store_true", help="print machine-readable results instead of tables")
    p.add_argument("--plot", metavar="FILE.png", help="draw the paths over the scene")
    return p


def plan_all(planner: Planner, queries, kinds, heading_rad) -> list[Plan]:
    plans = []
    v0 = planner.scene.max_speed
    for name, points in queries:
        tour = len(points) > 2
        for kind in kinds:
            if kind == "shortest":
                path = planner.tour(points, heading_rad) if tour else planner.shortest(*points, heading_rad)
            elif kind == "fastest":
                path = planner.fastest_tour(points, heading_rad) if tour else planner.fastest(*points, heading_rad)
            elif kind == "cornered":
                path = planner.cornered_tour(points)
            else:
                raise SceneError(f"unknown kind {kind!r}; use shortest, fastest or cornered")
            plans.append(Plan(name, kind, path, v0))
    return plans


def format_table(plans: list[Plan], scene) -> str:
    lines = [f"{'task':<11} {'kind':<9} {'length':>10} {'time (s)':>10} {'clearance':>10} {'arcs':>5}"]
    for p in plans:
        lines.append(
            f"{p.task:<11} {p.kind:<9} {p.length:>10.2f} {p.time:>10.4f} {p.path.clearance(scene):>10.4f} {len(p.path.arcs):>5}"
        )
    for p in plans:
        lines.append("")
        lines.append(f"{p.task} {p.kind}: arcs (start, centre, end, radius, direction)")
        for i, row in enumerate(p.path.arc_table(), 1):
            s, c, e = row["start"], row["center"], row["end"]
            lines.append(
                f"  {i:>2}  ({s[0]:8.2f}, {s[1]:8.2f})  ({c[0]:8.2f}, {c[1]:8.2f})  ({e[0]:8.2f}, {e[1]:8.2f})"
                f"  r={row['radius']:7.3f}  {row['direction']}"
            )
    return "\n".join(lines)


def plot(plans: list[Plan], scene, filename: str) -> None:
    try:
        import matplotlib
    except ImportError:
        raise SceneError('--plot needs matplotlib: pip install "sweeper-env[plot]"') from None

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from sweeper_env.planner.plot import draw_scene

    fig, ax = plt.subplots(figsize=(8, 8))
    draw_scene(ax, scene)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, p in enumerate(plans):
        pts = p.path.sample(1.0)
        ax.plot(pts[:, 0], pts[:, 1], color=colours[i % len(colours)], lw=1.4,
                ls="-" if p.kind == "shortest" else "--", label=f"{p.task} {p.kind}: {p.length:.1f}, {p.time:.1f} s")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7)
    fig.savefig(filename, dpi=120, bbox_inches="tight")
    plt.close(fig)


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    try:
        if args.plot:  # before any planning: a bad name would otherwise fail after the table
            output_file(args.plot, "--plot", PICTURE_SUFFIXES)
        scene = load_scene(args.scene) if args.scene else default_scene()
        planner = Planner(scene)
        heading = None if args.heading is None else math.radians(args.heading)
        if (args.start is None) != (args.goal is None):
            raise SceneError("--from and --to go together")
        if args.start is not None and args.tasks is not None:
            raise SceneError("--from/--to plan one query; leave out --tasks, or leave out --from and --to")
        if args.start is not None:
            queries = [("query", [np.array(args.start), np.array(args.goal)])]
        else:
            tasks = ",".join(PAPER_TASKS) if args.tasks is None else args.tasks
            queries = [(t, task_points(scene, t)) for t in tasks.split(",") if t]
        kinds = [k for k in args.kinds.split(",") if k]
        if not kinds or not queries:
            raise SceneError("--kinds and --tasks must each name at least one item")
        unknown = [k for k in kinds if k not in KINDS]
        if unknown:  # before any planning, so a typo costs nothing
            raise SceneError(f"unknown --kinds {unknown}; use {', '.join(KINDS)}")
        plans = plan_all(planner, queries, kinds, heading)
    except ValueError as exc:  # SceneError, PlanningError and the planner's refused arguments
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps({"results": [p.to_dict() for p in plans]}, indent=1))
    else:
        print(format_table(plans, scene))
    if args.plot:
        try:
            plot(plans, scene, args.plot)
        except SceneError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        except OSError as exc:
            print(f"error: cannot write --plot {args.plot}: {exc.strerror or exc}", file=sys.stderr)
            return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
