"""The evaluation protocol: --queries runs exactly the listed episodes, each judged against its own exact
optimum; --task overrides a model's stored task; the 95 % intervals are the textbook ones."""

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from agents.evaluate import mean_ci, summarize, wilson
from agents.suites import SUITES, load
from sweeper_env.planner import Planner

ROOT = Path(__file__).resolve().parent.parent


def evaluate(*args: str) -> subprocess.CompletedProcess:
    done = subprocess.run([sys.executable, "-m", "agents.evaluate", *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    return done


def test_queries_run_exactly_the_listed_episodes(tmp_path):
    queries = load(SUITES / "random-200.json")[:3]
    file = tmp_path / "q.json"
    file.write_text(json.dumps(queries))
    out = tmp_path / "e.json"
    evaluate("--agent", "tracker", "--queries", str(file), "--json", str(out))
    data = json.loads(out.read_text())
    assert data["task"] == "random" and data["episodes"] == 3 and len(data["per_episode"]) == 3
    planner = Planner()
    for q, episode in zip(queries, data["per_episode"]):
        # each episode's yardstick is the fastest path for its own start, heading and goal
        best = planner.fastest(np.array(q["start"]), np.array(q["goal"]), q["heading"]).duration(5.0)
        assert episode["optimal_time"] == pytest.approx(best, rel=1e-6)
        assert episode["time_ratio"] == pytest.approx(episode["path_time"] / best, rel=1e-6)


def test_malformed_query_files_are_refused_by_name(tmp_path):
    for text, expected in (('[{"start": [1, 2]}]', "goal"), ("{}", "list"), ("not json", "JSON")):
        file = tmp_path / "bad.json"
        file.write_text(text)
        done = subprocess.run([sys.executable, "-m", "agents.evaluate", "--agent", "tracker", "--queries", str(file)],
                              cwd=ROOT, capture_output=True, text=True)
        assert done.returncode == 2 and expected in done.stderr, done.stderr


def test_task_overrides_the_models_stored_task(tmp_path):
    model = ROOT / "agents" / "pretrained" / "O-B.zip"
    stored = json.loads(model.with_suffix(".json").read_text())
    assert stored["env_kwargs"]["task"] == "O-B"
    out = tmp_path / "e.json"
    done = evaluate("--agent", "ppo", "--model", str(model), "--task", "O-A", "--episodes", "1", "--json", str(out))
    assert "trained on O-B; evaluating it on O-A" in done.stderr
    data = json.loads(out.read_text())
    assert data["task"] == "O-A"
    episode = data["per_episode"][0]
    if episode["cause"] == "goal":  # judged against O-A's optimum, not O-B's
        planner = Planner()
        best = planner.fastest(planner.scene.point("O"), planner.scene.point("A")).duration(5.0)
        assert episode["optimal_time"] == pytest.approx(best, rel=1e-3)
    else:
        assert episode["optimal_time"] is None  # a failure has no optimum to report (null in the JSON)


@pytest.mark.parametrize("k,n", [(0, 10), (3, 10), (10, 10), (97, 200), (1, 1)])
def test_wilson_interval_matches_scipy(k, n):
    lo, hi = wilson(k, n)
    ref = stats.binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    assert lo == pytest.approx(ref.low, abs=1e-9) and hi == pytest.approx(ref.high, abs=1e-9)
    assert 0.0 <= lo <= k / n <= hi <= 1.0


def test_mean_interval_is_students_t():
    rng = np.random.default_rng(0)
    v = rng.normal(1.02, 0.01, 25)
    mean, lo, hi = mean_ci(list(v) + [math.nan])  # NaN (a failed episode's ratio) is left out
    ref = stats.t.interval(0.95, len(v) - 1, loc=v.mean(), scale=stats.sem(v))
    assert mean == pytest.approx(v.mean()) and (lo, hi) == pytest.approx(ref, abs=1e-12)
    assert all(math.isnan(x) for x in mean_ci([]))
    assert mean_ci([1.5]) == (1.5, 1.5, 1.5)


def test_summary_counts_causes_with_intervals():
    infos = [{"is_success": c == "goal", "cause": c, "time_ratio": 1.0 + 0.01 * i if c == "goal" else math.nan,
              "length_ratio": 1.0, "path_time": 10.0, "path_length": 50.0, "optimal_time": 10.0, "optimal_length": 50.0,
              "min_clearance": 10.5} for i, c in enumerate(["goal"] * 7 + ["collision"] * 2 + ["time_limit"])]
    s = summarize(infos, "random", "tracker")
    assert s["success_rate"] == 0.7 and s["collisions"] == 2 and s["timeouts"] == 1 and s["rollovers"] == 0
    lo, hi = wilson(2, 10)
    assert s["collisions_ci95"] == pytest.approx([10 * lo, 10 * hi])
    assert s["time_ratio_p90"] == pytest.approx(np.percentile([1.0 + 0.01 * i for i in range(7)], 90))


def test_the_asked_start_heading_overrides_a_stored_one():
    """A model trained with start_heading="random" among its env options is evaluated on the heading asked for:
    "default" is the task's own (for O-A the heading-free fastest path's), "random" draws one per episode."""
    from agents.evaluate import evaluate as run_evaluation

    stored = {"start_heading": "random", "speed_limiter": True}
    planner = Planner()
    best = planner.fastest(planner.scene.point("O"), planner.scene.point("A")).duration(5.0)
    default, _, _ = run_evaluation("tracker", "O-A", 1, None, "default", 0, stored)
    assert default["per_episode"][0]["optimal_time"] == pytest.approx(best, rel=1e-6)
    drawn, _, _ = run_evaluation("tracker", "O-A", 3, None, "random", 0, stored)
    optima = [e["optimal_time"] for e in drawn["per_episode"]]
    assert all(t > best + 1e-3 for t in optima) and len(set(optima)) == 3


def test_a_stored_step_limit_ends_episodes_with_the_envs_summary():
    """A model's stored max_episode_steps (the registered ids carry one) reaches the env, so a truncation
    there ends the episode with its summary (cause, clearance) instead of a bare TimeLimit step."""
    from agents.evaluate import evaluate as run_evaluation, make_env

    env = make_env("O-A", None, max_episode_steps=7)
    assert env.unwrapped.max_episode_steps == 7
    env.close()
    summary, trajectories, _ = run_evaluation("tracker", "O-A", 1, None, "default", 0, {"max_episode_steps": 7})
    assert summary["timeouts"] == 1 and summary["per_episode"][0]["cause"] == "time_limit"
    assert len(trajectories[0]) == 8 and summary["min_clearance"] >= 10  # start + 7 steps; the summary's clearance


def test_berth_pools_seeds_by_margin_and_refuses_a_malformed_spec(tmp_path, capsys):
    import json

    from agents import berth

    files = []
    for k, (success, ratio) in enumerate([(0.9, 1.08), (0.8, 1.10), (0.95, 1.06)]):
        f = tmp_path / f"s{k}.json"
        f.write_text(json.dumps({"success_rate": success, "time_ratio_mean": ratio}))
        files.append(f)
    rows = berth.learned_rows([f"0:{files[0]}", f"0:{files[1]}", f"1.0:{files[2]}"])
    assert [(r["margin"], r["seeds"]) for r in rows] == [(0.0, 2), (1.0, 1)]
    assert rows[0]["success"] == [0.9, 0.8] and rows[1]["time_ratio"] == [1.06]
    table = berth.format_rows(rows)
    assert "| ppo | 0 | 2 | 85.0 ± 5.0 % | 1.0900 ± 0.0100 |" in table
    for bad in (str(files[0]), f"wide:{files[0]}", "1.0:"):
        with pytest.raises(ValueError, match="MARGIN:FILE"):
            berth.learned_rows([bad])
    # the command line refuses before running any episode, and writes nothing
    assert berth.main(["--margins", "--ppo", "x.json", "--json", str(tmp_path / "out.json")]) == 2
    assert "MARGIN:FILE" in capsys.readouterr().err and not (tmp_path / "out.json").exists()
    assert berth.main(["--margins", "--ppo", f"1:{files[2]}", "--json", str(tmp_path / "out.json"),
                       "--plot", str(tmp_path / "out.png")]) == 0
    assert json.loads((tmp_path / "out.json").read_text())["rows"][0]["margin"] == 1.0
    assert (tmp_path / "out.png").stat().st_size > 0


def test_a_run_folders_best_model_reads_the_runs_settings_not_its_selection_record(tmp_path):
    """train.py keeps best_model.json (the kept checkpoint's rank) beside best_model.zip: the settings the model
    is evaluated with are still the run's config.json (the route hint, say), a shipped <model>.json's where
    that is what lies beside it."""
    import json

    from agents.evaluate import run_config

    (tmp_path / "config.json").write_text(json.dumps({"algo": "ppo", "env_kwargs": {"task": "scenes", "route_hint": True}}))
    (tmp_path / "best_model.json").write_text(json.dumps({"timesteps": 800000, "success_rate": 0.98}))
    assert run_config(tmp_path / "best_model.zip")["env_kwargs"]["route_hint"] is True
    (tmp_path / "shipped.json").write_text(json.dumps({"algo": "ppo", "env_kwargs": {"task": "random"}}))
    assert run_config(tmp_path / "shipped.zip")["env_kwargs"] == {"task": "random"}
