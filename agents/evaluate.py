"""Evaluate an agent against the planner's optimum: ``python -m agents.evaluate --agent ppo --task O-A``.

Runs N seeded episodes (or exactly the episodes of ``--queries FILE``) with a deterministic policy and
reports the success rate, the time and length ratios to the exact fastest time and shortest length for
each episode's own start, heading and goal (mean, p90), the minimum clearance, and the counts of
collisions, rollovers, time-outs and leaving the square, with 95 % confidence intervals over episodes.
``--json`` writes them (per episode too), ``--plot`` draws the trajectories over the analytic path. Agent
kinds come from :data:`agents.registry.AGENTS`.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path as FilePath

import numpy as np

from .base import Agent
from .registry import AGENTS, make_agent
from .hyper import StoreDict
from .rollout import rollout
from .suites import query_options
from sweeper_env.env.episode import NO_VALUE, Cause
from sweeper_env.files import PICTURE_SUFFIXES, output_file
from sweeper_env.planner import PlanningError
from sweeper_env.tasks import TASKS

PRETRAINED = FilePath(__file__).parent / "pretrained"
CAUSES = ("collision", "rollover", "time_limit", "out_of_bounds")


def run_config(model: FilePath) -> dict:
    """What a model was trained with: its run's config.json (beside it, or above a train.py checkpoint in the
    run's ``checkpoints/``), ``<model>.json`` beside it (shipped ones), or an RL Zoo run's ``ENV/args.yml``
    (its env id's registered options with the run's ``--env-kwargs``)."""
    model = FilePath(model)
    for cfg in (model.with_suffix(".json"), model.parent / "config.json", model.parent.parent / "config.json"):
        if cfg.exists():
            data = dict(json.loads(cfg.read_text()))
            # a run's best_model.json beside best_model.zip is its selection record, not its settings
            if cfg.name == "config.json" or "env_kwargs" in data:
                return data
    zoo = sorted(model.parent.glob("*/args.yml"))
    return zoo_config(zoo[0]) if zoo else {}


#: The policy classes' modules by Stable-Baselines3 algorithm (what a model zip's data names).
_POLICY_MODULES = {"ppo": "stable_baselines3.common.policies", "sac": "stable_baselines3.sac.policies",
                   "td3": "stable_baselines3.td3.policies"}


def model_algorithm(model: FilePath, stored: dict | None = None) -> str | None:
    """The algorithm a model was trained with: its run settings' ``algo``, else read from the zip's data (the
    policy class it names); None where neither tells."""
    if stored and stored.get("algo"):
        return str(stored["algo"])
    import zipfile

    try:
        with zipfile.ZipFile(model) as z:
            data = json.loads(z.read("data"))
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        return None
    module = str((data.get("policy_class") or {}).get("__module__", ""))
    found = [algo for algo, prefix in _POLICY_MODULES.items() if module == prefix]
    if found == ["ppo"] and "clip_range" not in data:
        return None  # an actor-critic policy that is not PPO's (A2C's, say): the zip does not say which
    return found[0] if found else None


def zoo_config(args_file: FilePath) -> dict:
    """The run settings in an RL Zoo ``args.yml``, as train.py's config.json has them."""
    import gymnasium as gym
    import yaml

    import sweeper_env  # noqa: F401  (registers the environments)

    class ZooLoader(yaml.SafeLoader):
        """The Zoo writes its settings as OrderedDicts; read them as plain dicts without running Python tags."""

    ZooLoader.add_constructor("tag:yaml.org,2002:python/object/apply:collections.OrderedDict",
                              lambda loader, node: dict(loader.construct_sequence(node.value[0], deep=True)))
    try:
        args = yaml.load(FilePath(args_file).read_text(), Loader=ZooLoader)
        env_id = args["env"]
        env_kwargs = {**gym.spec(env_id).kwargs, **(args.get("env_kwargs") or {})}
    except (OSError, yaml.YAMLError, KeyError, TypeError, gym.error.Error) as exc:
        raise ValueError(f"{args_file}: not a readable RL Zoo args.yml of a sweeper_env id ({exc})") from exc
    return {"env_id": env_id, "env_kwargs": env_kwargs, "algo": args.get("algo"), "seed": args.get("seed"),
            "source": str(args_file)}


#: Env options that only make training stricter (``safety_margin``) or cheaper (``mover_baseline=False``): an
#: evaluation leaves them out and judges by the task's rule, with every yardstick.
TRAINING_ONLY = ("safety_margin", "mover_baseline")


def judged_kwargs(env_kwargs: dict) -> dict:
    """``env_kwargs`` without the training-only options (:data:`TRAINING_ONLY`): the options to evaluate in."""
    return {k: v for k, v in env_kwargs.items() if k not in TRAINING_ONLY}


def run_env_kwargs(model: FilePath) -> dict:
    """The env options a model was trained with, less its task (which ``--task`` may override) and the
    training-only ones."""
    kwargs = judged_kwargs(run_config(model).get("env_kwargs", {}))
    kwargs.pop("task", None)
    return kwargs


def make_env(task: str, start_heading=None, **kwargs):
    """The env of ``Sweeper-v0`` with these options (a stored ``max_episode_steps`` is the env's own option:
    it truncates there itself, with the episode's summary)."""
    import dataclasses

    import gymnasium as gym

    import sweeper_env  # noqa: F401  (registers the environments)

    spec = gym.spec("sweeper_env/Sweeper-v0")
    steps = kwargs.pop("max_episode_steps", None)
    if steps is not None:  # gym.make would take the keyword for a TimeLimit of its own, cutting without a summary
        spec = dataclasses.replace(spec, kwargs={**spec.kwargs, "max_episode_steps": steps})
    return gym.make(spec, task=task, start_heading=start_heading, **kwargs)


def run_episodes(agent: Agent, env, episodes: int, seed: int = 0, queries: list[dict] | None = None):
    """(final infos, trajectories) of ``episodes`` seeded episodes, or of exactly the listed ``queries``."""
    infos, trajectories = [], []
    plan = queries if queries is not None else [None] * episodes
    for k, query in enumerate(plan):
        options = None if query is None else query_options(query)
        info, trail = rollout(env, agent, seed + k, options)
        infos.append(info)
        trajectories.append(trail)
    return infos, trajectories


def wilson(successes: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """95 % Wilson score interval of a success rate (sound at 0 % and 100 %, unlike the normal one)."""
    if n == 0:
        return math.nan, math.nan
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    # exactly 0 below no success and 1 above all successes (rounding leaves 1 - 1e-16)
    return (0.0 if successes == 0 else max(0.0, centre - half)), (1.0 if successes == n else min(1.0, centre + half))


def mean_ci(values) -> tuple[float, float, float]:
    """(mean, low, high): the 95 % Student-t interval of a mean over episodes (NaN without two values)."""
    from scipy import stats

    v = np.asarray([x for x in values if np.isfinite(x)], float)
    if len(v) == 0:
        return math.nan, math.nan, math.nan
    if len(v) == 1 or np.all(v == v[0]):
        return float(v.mean()), float(v.mean()), float(v.mean())
    half = stats.t.ppf(0.975, len(v) - 1) * v.std(ddof=1) / math.sqrt(len(v))
    return float(v.mean()), float(v.mean() - half), float(v.mean() + half)


def _known(value):
    """A figure of an info, or None (null in JSON) for the env's sentinel of a figure that does not exist."""
    return None if value is None or value == NO_VALUE or (isinstance(value, float) and math.isnan(value)) else value


def summarize(infos: list[dict], task: str, agent: str) -> dict:
    ok = [i for i in infos if i["is_success"]]
    judged = [i for i in ok if _known(i["time_ratio"]) is not None]  # a success with a yardstick to judge by
    n = len(infos)
    time_ratio = mean_ci([i["time_ratio"] for i in judged])
    length_ratio = mean_ci([i["length_ratio"] for i in judged])
    summary = {
        "task": task, "agent": agent, "episodes": n, "success_rate": len(ok) / n,
        "success_rate_ci95": list(wilson(len(ok), n)),
        "time_mean": mean_ci([i["path_time"] for i in ok])[0], "length_mean": mean_ci([i["path_length"] for i in ok])[0],
        "time_ratio_mean": time_ratio[0], "time_ratio_ci95": list(time_ratio[1:]),
        "time_ratio_p90": float(np.percentile([i["time_ratio"] for i in judged], 90)) if judged else math.nan,
        "length_ratio_mean": length_ratio[0], "length_ratio_ci95": list(length_ratio[1:]),
        "optimal_time_mean": mean_ci([i["optimal_time"] for i in judged])[0],
        "optimal_length_mean": mean_ci([i["optimal_length"] for i in judged])[0],
        # successes the planner finds no legal path for (from a heading it refuses): no yardstick to judge by
        "no_yardstick": len(ok) - len(judged),
        "min_clearance": float(min(i["min_clearance"] for i in infos)),
    }
    for cause, key in zip(CAUSES, ("collisions", "rollovers", "timeouts", "out_of_bounds")):
        count = sum(Cause.of(i["cause"]) == Cause.of(cause) for i in infos)
        summary[key] = count
        summary[f"{key}_ci95"] = [v * n for v in wilson(count, n)]
    summary["per_episode"] = [{"cause": str(Cause.of(i["cause"])), "time_ratio": _known(i["time_ratio"]),
                               "length_ratio": _known(i["length_ratio"]), "path_time": i["path_time"],
                               "optimal_time": _known(i["optimal_time"])} for i in infos]
    if "baseline_time" in infos[0]:
        summary.update(mover_figures(infos))
        for row, i in zip(summary["per_episode"], infos):
            row["baseline_time"] = _known(i["baseline_time"])
            row["time_ratio_baseline"] = _known(i["time_ratio_baseline"])
    return summary


#: A success "beats the baseline" when it is faster by more than this (seconds): the 2-unit goal tolerance at
#: top speed, which any driver gains over a plan that drives to the goal point itself.
BEAT_MARGIN = 0.4


def mover_figures(infos: list[dict]) -> dict:
    """Among movers: how many episodes have a baseline, the success rate on those, the time against the
    baseline and against the static optimum (the lower bound), and how often a success beat the baseline (by
    more than :data:`BEAT_MARGIN`)."""
    with_base = [i for i in infos if _known(i["baseline_time"]) is not None]
    ok = [i for i in with_base if i["is_success"]]
    ratio = mean_ci([i["time_ratio_baseline"] for i in ok])
    static = [i["time_ratio_static"] for i in infos if i["is_success"] and _known(i["time_ratio_static"]) is not None]
    return {"baseline_episodes": len(with_base), "no_baseline": len(infos) - len(with_base),
            "success_rate_with_baseline": len(ok) / len(with_base) if with_base else math.nan,
            "time_ratio_baseline_mean": ratio[0], "time_ratio_baseline_ci95": list(ratio[1:]),
            "time_ratio_static_mean": mean_ci(static)[0],
            "beats_baseline": sum(i["path_time"] < i["baseline_time"] - BEAT_MARGIN for i in ok)}


def evaluate(agent: str, task: str, episodes: int, model=None, start_heading="default", seed: int = 0,
             env_kwargs: dict | None = None, queries: list[dict] | None = None) -> tuple[dict, list[np.ndarray], object]:
    """Run the episodes; returns (summary dict, trajectories, (scene, optimum pieces) for the plot).

    ``start_heading`` ("default": the task's own, "random", or radians) decides the start heading; a
    ``start_heading`` among ``env_kwargs`` (a model's stored training option) gives way to it."""
    heading = None if start_heading == "default" else start_heading
    kwargs = {k: v for k, v in (env_kwargs or {}).items() if k != "start_heading"}
    env = make_env(task, heading, **kwargs)
    infos, trajectories = run_episodes(make_agent(agent, model), env, episodes, seed, queries)
    base = env.unwrapped
    try:
        best = (base.scene, base.optimum["pieces"])
    except PlanningError:  # the last episode's heading has no legal path: the picture goes without an optimum
        best = (base.scene, [])
    env.close()
    return summarize(infos, task, agent), trajectories, best


def format_rows(rows: list[dict]) -> str:
    head = f"{'agent':<8} {'task':<10} {'eps':>4} {'success':>8} {'time':>8} {'t/opt':>7} {'length':>8} {'l/opt':>7} {'clear':>7} {'coll':>5} {'roll':>5} {'t-out':>5}"
    out = [head]
    for r in rows:
        out.append(
            f"{r['agent']:<8} {r['task']:<10} {r['episodes']:>4} {r['success_rate']:>8.0%} {r['time_mean']:>8.2f} "
            f"{r['time_ratio_mean']:>7.4f} {r['length_mean']:>8.2f} {r['length_ratio_mean']:>7.4f} "
            f"{r['min_clearance']:>7.3f} {r['collisions']:>5} {r['rollovers']:>5} {r['timeouts']:>5}"
        )
    movers = [r for r in rows if "baseline_episodes" in r]
    if movers:  # among movers: against the baseline planner (and the static optimum, the lower bound)
        out.append(f"{'agent':<8} {'task':<10} {'w/base':>6} {'success':>8} {'t/base':>7} {'t/static':>8} {'beats':>5}")
        for r in movers:
            out.append(f"{r['agent']:<8} {r['task']:<10} {r['baseline_episodes']:>6} {r['success_rate_with_baseline']:>8.1%} "
                       f"{r['time_ratio_baseline_mean']:>7.4f} {r['time_ratio_static_mean']:>8.4f} {r['beats_baseline']:>5}")
    return "\n".join(out)


def plot_trajectories(filename, optimum_info, runs: dict[str, list[np.ndarray]], title: str = "") -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from sweeper_env.planner.path import Path
    from sweeper_env.planner.plot import draw_scene

    scene, pieces = optimum_info
    fig, ax = plt.subplots(figsize=(7, 7))
    draw_scene(ax, scene)
    if pieces:
        best = Path.from_dicts(pieces).sample(1.0)
        ax.plot(best[:, 0], best[:, 1], color="black", lw=2.5, alpha=0.5, label="planner: fastest")
    for name, trajs in runs.items():
        colour = AGENTS[name].colour if name in AGENTS else "tab:gray"
        for i, t in enumerate(trajs):
            ax.plot(t[:, 0], t[:, 1], color=colour, lw=1, alpha=0.6, label=name if i == 0 else None)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.set_title(title)
    fig.savefig(filename, dpi=110, bbox_inches="tight")
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m agents.evaluate", description=__doc__.split("\n")[0])
    ap.add_argument("--agent", choices=list(AGENTS), required=True)
    ap.add_argument("--task", choices=list(TASKS),
                    help="the task (default: the model's own, else O-A); overrides a model's stored task")
    src = ap.add_mutually_exclusive_group()
    src.add_argument("--model", help="a trained model .zip (from train.py's run directory)")
    src.add_argument("--pretrained", action="store_true", help="the model shipped in agents/pretrained/ for --task")
    ap.add_argument("--episodes", type=int, default=50)
    ap.add_argument("--queries", help="run exactly these episodes: a JSON list of "
                    '{"start": [x, y], "heading": rad, "goal": [x, y]}, or a shipped suite by name (random-200)')
    ap.add_argument("--start-heading", default="default", choices=["default", "random"],
                    help="the task's own start heading (default; for the fixed tasks the fastest path's) or a seeded "
                    "random legal heading per episode, whatever heading the model was trained with")
    ap.add_argument("--scene", help="a scene file to run on (any task that names no points of its own: "
                    "--task random), in place of the CUMCM-2012 scene")
    ap.add_argument("--env-kwargs", nargs="+", action=StoreDict, default={}, metavar="KEY:VALUE",
                    help="env options over the model's stored ones (e.g. safety_margin:0 near_penalty:0.5)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", help="write the summary here")
    ap.add_argument("--plot", help="draw the trajectories over the analytic path (PNG)")
    args = ap.parse_args(argv)
    if args.episodes < 1:
        ap.error("--episodes must be at least 1")
    try:  # the files written at the end, checked before any episode
        if args.json:
            output_file(args.json, "--json", (".json",))
        if args.plot:
            output_file(args.plot, "--plot", PICTURE_SUFFIXES)
    except ValueError as exc:
        ap.error(str(exc))
    queries = None
    if args.queries is not None:
        from .suites import load

        try:
            queries = load(args.queries)
        except ValueError as exc:
            ap.error(str(exc))
    model, stored = None, {}
    if AGENTS[args.agent].learned:
        if args.pretrained:
            model = PRETRAINED / f"{args.task or 'O-A'}.zip"
            if not model.exists():
                ap.error(f"no pretrained model for {args.task or 'O-A'} in {PRETRAINED}")
            shipped = model_algorithm(model, run_config(model))
            if shipped != args.agent:
                ap.error(f"the shipped model for {args.task or 'O-A'} is a {shipped.upper()} model; use --agent {shipped}")
        elif args.model:
            model = FilePath(args.model)
            if not model.exists():
                ap.error(f"model {model} does not exist")
        else:
            ap.error(f"--agent {args.agent} needs --model PATH or --pretrained")
        try:
            stored = run_config(model)
        except ValueError as exc:
            ap.error(str(exc))
        algo = model_algorithm(model, stored)
        if algo is not None and algo != args.agent:
            ap.error(f"{model} is a {algo.upper()} model; evaluate it with --agent {algo}")
        if not stored:
            print(f"warning: {model} has no run settings beside it (config.json, {model.with_suffix('.json').name} or an "
                  f"RL Zoo args.yml): it runs on the default env options, which need not be the ones it was trained "
                  f"with (the speed limiter, the route hint)", file=sys.stderr)
    trained_on = stored.get("env_kwargs", {}).get("task") or stored.get("task")
    from .suites import on_drawn_scenes, validate

    drawn = queries is not None and on_drawn_scenes(queries)
    task = args.task or (("scenes" if drawn else "random") if queries is not None else None) or trained_on or "O-A"
    if queries is not None and not TASKS[task].random:
        ap.error("--queries gives each episode's start, heading and goal: use it with a random task (--task random, "
                 "or --task scenes for queries on drawn scenes)")
    if drawn and TASKS[task].scene is None:
        ap.error(f"{args.queries} names a scene seed per episode: use it with a task of drawn scenes (--task scenes)")
    if queries is not None and not drawn and TASKS[task].scene is not None:
        ap.error(f"{args.queries} is on one scene, not on drawn ones: use it with --task random")
    if args.scene is not None and (not TASKS[task].random or TASKS[task].scene is not None):
        ap.error("--scene replaces the CUMCM-2012 scene: use it with --task random (fixed tasks name its points, and "
                 "tasks of drawn scenes draw their own)")
    if trained_on and trained_on != task:
        print(f"note: {model} was trained on {trained_on}; evaluating it on {task}", file=sys.stderr)
    env_kwargs = run_env_kwargs(model) if model is not None else {}
    env_kwargs.update(args.env_kwargs)
    if args.scene is not None:
        from sweeper_env.scene import load_scene

        try:
            env_kwargs["scene"] = load_scene(args.scene)
        except ValueError as exc:
            ap.error(str(exc))
    if queries is not None:
        try:
            validate(queries, args.queries, scene=env_kwargs.get("scene"), scenes=TASKS[task].scene or "random")
        except ValueError as exc:
            ap.error(str(exc))
    episodes = len(queries) if queries is not None else args.episodes
    summary, trajs, best = evaluate(args.agent, task, episodes, model, args.start_heading, args.seed,
                                    env_kwargs, queries)
    print(format_rows([summary]))
    if args.json:
        FilePath(args.json).write_text(json.dumps(summary, indent=1))
    if args.plot:
        plot_trajectories(args.plot, best, {args.agent: trajs}, f"{task}: {args.agent}")
    return 0


def cli() -> None:
    """The ``sweeper-evaluate`` console script."""
    raise SystemExit(main())


if __name__ == "__main__":
    cli()
