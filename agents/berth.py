"""What a berth costs: ``python -m agents.berth --ppo 0:A.json --ppo 1.0:B.json --json out.json --plot out.png``.

A policy that keeps a berth of m units beyond the 10-unit clearance collides less and drives longer. This
measures the trade-off on one suite (random-200 by default): the tracker of the fastest path, planned with
margins ``--margins`` (its plans stay that far beyond the limit), and learned agents trained under a
``safety_margin``, read from their ``agents.evaluate --json`` summaries (``MARGIN:FILE``, several files of
one margin being its seeds). Prints one row per (agent, margin) and draws success against time ratio, one
point per agent and margin (the seeds' mean, with their spread as error bars).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from . import suites
from .evaluate import make_env, run_episodes, summarize
from .tracker import Tracker
from sweeper_env.files import output_file


def tracker_rows(margins: list[float], queries: list[dict], task: str = "random") -> list[dict]:
    """The tracker planned with each margin, on ``queries`` of ``task`` (the task's registered options)."""
    rows = []
    for margin in margins:
        env = make_env(task, None, speed_limiter=True, route_hint=True)
        infos, _ = run_episodes(Tracker(margin=margin), env, len(queries), 0, queries)
        env.close()
        summary = summarize(infos, task, "tracker")
        rows.append({"agent": "tracker", "margin": margin, "seeds": 1,
                     "success": [summary["success_rate"]], "time_ratio": [summary["time_ratio_mean"]]})
        print(f"tracker margin {margin:g}: {summary['success_rate']:.1%}, time ratio {summary['time_ratio_mean']:.4f}",
              flush=True)
    return rows


def learned_rows(specs: list[str], agent: str = "ppo") -> list[dict]:
    """Rows of ``MARGIN:FILE`` summaries (``agents.evaluate --json``), the files of one margin pooled as seeds."""
    by_margin: dict[float, list[dict]] = defaultdict(list)
    for spec in specs:
        margin, sep, file = spec.partition(":")
        try:
            value = float(margin)
        except ValueError:
            value = None
        if not sep or value is None or not file:
            raise ValueError(f"--{agent} {spec!r}: expected MARGIN:FILE, for example 1.0:runs/a/random-200.json")
        summary = json.loads(Path(file).read_text())
        by_margin[value].append(summary)
    return [{"agent": agent, "margin": m, "seeds": len(s), "success": [x["success_rate"] for x in s],
             "time_ratio": [x["time_ratio_mean"] for x in s]} for m, s in sorted(by_margin.items())]


def format_rows(rows: list[dict]) -> str:
    out = ["| agent | margin | seeds | success | time ratio |", "|---|---|---|---|---|"]
    for r in rows:
        s, t = np.array(r["success"]) * 100, np.array(r["time_ratio"])
        spread = (lambda a, f: f"{a.mean():{f}} ± {a.std():{f}}" if len(a) > 1 else f"{a.mean():{f}}")
        out.append(f"| {r['agent']} | {r['margin']:g} | {r['seeds']} | {spread(s, '.1f')} % | {spread(t, '.4f')} |")
    return "\n".join(out)


def plot(rows: list[dict], path: Path, suite: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for agent, marker in (("tracker", "o"), ("ppo", "s")):
        mine = [r for r in rows if r["agent"] == agent]
        if not mine:
            continue
        t = np.array([np.mean(r["time_ratio"]) for r in mine])
        s = np.array([np.mean(r["success"]) * 100 for r in mine])
        ax.errorbar(t, s, xerr=[np.std(r["time_ratio"]) for r in mine], yerr=[np.std(r["success"]) * 100 for r in mine],
                    marker=marker, capsize=3, label=agent if agent == "tracker" else f"{agent} (seeds' mean ± std)")
        if agent == "tracker":  # its points sit close together: one label, left to right
            ax.annotate("margins " + ", ".join(f"{r['margin']:g}" for r in sorted(mine, key=lambda r: r["margin"])) +
                        " (left to right)", (t.min(), s.min()), textcoords="offset points", xytext=(0, -14), fontsize=8)
            continue
        for r, x, y in zip(mine, t, s):
            ax.annotate(f"margin {r['margin']:g}", (x, y), textcoords="offset points", xytext=(5, -12), fontsize=8)
    ax.set_xlabel("mean time ratio of the successes (1 = the exact optimum)")
    ax.set_ylabel("success (%)")
    ax.set_title(f"What a berth costs, on {suite}")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m agents.berth", description=__doc__.split("\n\n")[0])
    ap.add_argument("--queries", default="random-200", help="a shipped suite's name or a queries file")
    ap.add_argument("--margins", type=float, nargs="*", default=[0.3, 1.0, 2.0, 3.0],
                    help="the tracker's planning margins (none: leave the tracker out)")
    ap.add_argument("--ppo", action="append", default=[], metavar="MARGIN:FILE",
                    help="a learned agent's evaluate --json summary on the same suite, trained under MARGIN")
    ap.add_argument("--json", type=Path, help="write the rows here")
    ap.add_argument("--plot", type=Path, help="draw success against time ratio (PNG)")
    args = ap.parse_args(argv)
    try:
        for out, what, suffixes in ((args.json, "--json", (".json",)), (args.plot, "--plot", (".png",))):
            if out is not None:
                output_file(out, what, suffixes)
        queries = suites.load(args.queries)
        rows = learned_rows(args.ppo)
    except (ValueError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    rows = tracker_rows(args.margins, queries) + rows
    print(format_rows(rows))
    if args.json:
        args.json.write_text(json.dumps({"queries": str(args.queries), "rows": rows}, indent=1))
    if args.plot:
        plot(rows, args.plot, Path(str(args.queries)).stem)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
