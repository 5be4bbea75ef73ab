"""Regression tests for the second reliability sweep: each case below failed on the main of 2026-12-16."""

import json
import math
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import sweeper_env  # noqa: F401
from sweeper_env.env import SweeperEnv
from sweeper_env.planner import PlanningError, planner_for

ROOT = Path(__file__).resolve().parent.parent


# -- every drawn episode can be won ------------------------------------------------------------------------

@pytest.mark.parametrize("seed", [200, 2198, 3149, 3174, 3605])
def test_the_random_headings_that_had_no_path_are_not_drawn(seed):
    """These seeds drew a heading the planner refuses (-2.254 for seed 200)."""
    env = gym.make("sweeper_env/SweeperRandom-v0")
    env.reset(seed=seed)
    ep = env.unwrapped.episode
    planner_for(ep.scene).shortest(ep.start, ep.goal, ep.heading)  # raises PlanningError if not


def test_every_drawn_heading_has_a_legal_path():
    """1,500 draws (about 130 of them settled by the planner, the others by a whole legal turning circle)."""
    env = SweeperEnv(task="random")
    planner = planner_for(env.scene)
    for seed in range(4000, 5500):
        points, heading, _ = env.draw_episode(seed=seed)
        try:
            planner.shortest(points[0], points[1], heading)
        except PlanningError as exc:
            pytest.fail(f"seed {seed}: drawn heading {heading} has no legal path ({exc})")


def test_an_evaluation_over_those_seeds_writes_its_json(tmp_path):
    out = tmp_path / "out.json"
    done = subprocess.run([sys.executable, "-m", "agents.evaluate", "--agent", "tracker", "--task", "random",
                           "--episodes", "3", "--seed", "198", "--json", str(out)], cwd=ROOT, capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    data = json.loads(out.read_text())
    assert data["episodes"] == 3 and data["success_rate"] == 1.0 and data["no_yardstick"] == 0


# -- bounded work and validated inputs -------------------------------------------------------------------

def test_random_scene_refuses_what_it_cannot_build():
    from sweeper_env.scene import SceneError, random_scene

    with pytest.raises(SceneError, match="whole number"):
        random_scene(2.5)  # built 3 obstacles
    with pytest.raises(SceneError, match="do not fit"):
        random_scene(4, radius=(140, 141))  # never returned


def test_distances_refuse_points_that_are_not_finite_or_outside_the_bounds():
    planner = planner_for(SweeperEnv().scene)
    exact = planner.goal_distances((300, 300))
    with pytest.raises(ValueError, match="not finite"):
        exact(np.array([[np.nan, 100.0]]))  # was inf
    with pytest.raises(ValueError, match="outside the bounds"):
        exact(np.array([[-50.0, 900.0]]))  # was a finite distance
    field = planner.distance_field((300, 300))
    with pytest.raises(ValueError, match="outside the bounds"):
        field.at(-50, 900)
    with pytest.raises(ValueError, match="not finite"):
        field(np.array([[100.0, np.inf]]))
    assert np.isfinite(field.at(0.0, 0.0)) and np.isfinite(exact(np.array([[0.0, 0.0]]))).all()


def test_compute_reward_refuses_infos_that_do_not_pair_with_the_goals():
    env = SweeperEnv(task="random", obs_mode="goal")
    env.reset(seed=0)
    a, d = np.zeros((3, 2)), np.ones((3, 2))
    with pytest.raises(ValueError, match="3 goal pairs but 2 infos"):
        env.compute_reward(a, d, [{"cost": 1.0, "penalty": 9.0}] * 2)  # dropped the penalty silently


def test_a_slow_speed_law_cannot_hang_the_fastest_path_search():
    """min_turn_radius 3 makes v(3) about 5.6e-4: every route's length / 5 is below the time, and the search
    ran on (550 s and more); now it stops after MAX_ROUTES routes, says so, and answers legally."""
    import dataclasses

    from independent import assert_legal
    from sweeper_env.planner import Planner
    from sweeper_env.planner.fastest import MAX_ROUTES
    from sweeper_env.scene import default_scene

    scene = dataclasses.replace(default_scene(), min_turn_radius=3.0)
    start, goal = np.array([3.775, 209.353]), np.array([262.332, 7.762])
    with pytest.warns(RuntimeWarning, match=f"stopped after {MAX_ROUTES} routes"):
        path = Planner(scene).fastest(start, goal, heading_rad=-3.0704)
    assert_legal(scene, path, start, goal, heading=-3.0704)
    assert path.duration(scene.max_speed) <= Planner(scene).shortest(start, goal, -3.0704).duration(scene.max_speed)


# -- the cache cannot lie ----------------------------------------------------------------------------------

def _entry(tmp_path, monkeypatch):
    from sweeper_env.env import optimum

    monkeypatch.setenv("SWEEPER_ENV_CACHE", str(tmp_path))
    monkeypatch.setattr(optimum, "DISK_MIN_S", 0.0)
    optimum._fastest_cached.cache_clear()
    return optimum


def test_a_deeply_nested_entry_is_recomputed(tmp_path, monkeypatch):
    from sweeper_env.env.optimum import CacheWarning

    optimum = _entry(tmp_path, monkeypatch)
    scene = SweeperEnv().scene
    best = optimum.fastest(scene, [(0, 0), (300, 300)], None)["time"]
    (entry,) = tmp_path.glob("fastest-*.json")
    entry.write_text("[" * 400_000)  # 400 kB, under the size cap: json raised RecursionError
    optimum._fastest_cached.cache_clear()
    with pytest.warns(CacheWarning, match="nested too deep"):
        assert optimum.fastest(scene, [(0, 0), (300, 300)], None)["time"] == best


def test_a_legal_but_slower_path_with_a_recomputed_checksum_is_not_served(tmp_path, monkeypatch):
    """The tour's entry replaced by the smooth (shortest) tour, legal and 22 s slower, with its SHA-256
    checksum recomputed as the old format had it: it was served as the optimum (568.65 s for 546.43)."""
    import hashlib

    from sweeper_env.env.optimum import CacheWarning

    optimum = _entry(tmp_path, monkeypatch)
    scene = SweeperEnv().scene
    points = [(0, 0), (300, 300), (100, 700), (700, 640), (0, 0)]
    best = optimum.fastest(scene, points, None)
    (file,) = tmp_path.glob("fastest-*.json")
    entry = json.loads(file.read_text())
    slow = planner_for(scene).tour([np.array(p, float) for p in points])
    entry["payload"] = {"time": slow.duration(scene.max_speed), "length": slow.length,
                        "start_heading": slow.start_heading, "pieces": slow.to_dicts()}
    text = json.dumps([entry["key"], entry["query"], entry["payload"]], sort_keys=True, separators=(",", ":"))
    entry["checksum"] = hashlib.sha256(text.encode()).hexdigest()
    file.write_text(json.dumps(entry))
    optimum._fastest_cached.cache_clear()
    with pytest.warns(CacheWarning, match="signature"):
        assert optimum.fastest(scene, points, None)["time"] == pytest.approx(best["time"])
    assert best["time"] < slow.duration(scene.max_speed) - 20


def test_the_code_key_covers_every_module_the_answer_depends_on(monkeypatch):
    from sweeper_env.env import optimum

    root = Path(sweeper_env.__file__).parent
    files = {str(f.relative_to(root)) for pattern in optimum.CODE_MODULES for f in root.glob(pattern)}
    assert {"geometry.py", "pieces.py", "robot.py", "planner/fastest.py", "kernels/__init__.py",
            "scene/model.py"} <= files
    before = optimum._code_key()
    real = Path.read_bytes
    monkeypatch.setattr(Path, "read_bytes", lambda self: real(self) + (b"#" if self.name == "pieces.py" else b""))
    optimum._code_key.cache_clear()
    try:
        assert optimum._code_key() != before  # a changed pieces.py serves no stale optimum
    finally:
        monkeypatch.undo()
        optimum._code_key.cache_clear()


# -- errors early and by name ------------------------------------------------------------------------------

def run_module(*args, cwd=ROOT) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", *args], cwd=cwd, capture_output=True, text=True, timeout=600)


@pytest.mark.parametrize("flag,value,message", [
    ("--json", "/missing/dir/out.json", "the folder /missing/dir does not exist"),  # failed after every episode
    ("--plot", "pictures", "give a file name ending in"),  # wrote pictures.png and exited 0
    ("--json", ".", "is a folder"),
])
def test_evaluate_checks_its_output_files_before_any_episode(flag, value, message):
    done = run_module("agents.evaluate", "--agent", "tracker", "--task", "O-A", "--episodes", "1", flag, value)
    assert done.returncode == 2 and message in done.stderr and "Traceback" not in done.stderr


def test_the_planner_cli_checks_its_picture_before_the_table():
    done = run_module("sweeper_env.planner", "--tasks", "O-A", "--kinds", "shortest", "--plot", "x.txt")
    assert done.returncode == 2 and "give a file name ending in" in done.stderr and not done.stdout  # no table first


@pytest.mark.parametrize("entry,message", [
    ({"start": [300, 500], "goal": [20, 20]}, "start (300, 500) is"),  # inside an obstacle's margin
    ({"start": [1, 2, 3], "goal": [20, 20]}, "two finite numbers"),
    ({"start": [20, 20], "goal": [700, 640], "heading": "north"}, "heading must be a finite number"),
    ({"start": [20, 20], "goal": [700, 640], "heading": float("nan")}, "heading must be a finite number"),
    (None, "entry 0 must be"),
])
def test_query_files_are_checked_before_any_episode(entry, message, tmp_path):
    from agents.suites import load, validate

    file = tmp_path / "q.json"
    file.write_text(json.dumps([entry]).replace("NaN", "NaN"))
    with pytest.raises(ValueError, match="entry 0"):
        validate(load(file), file)
    done = run_module("agents.evaluate", "--agent", "tracker", "--task", "random", "--queries", str(file))
    assert done.returncode == 2 and message in done.stderr and "Traceback" not in done.stderr


def test_a_query_without_a_legal_path_is_refused_by_name(tmp_path):
    from agents.suites import load, validate

    file = tmp_path / "q.json"
    file.write_text(json.dumps([{"start": [5.0, 300.0], "heading": math.pi, "goal": [700, 640]}]))  # facing the wall
    with pytest.raises(ValueError, match="entry 0: no legal path"):
        validate(load(file), file)


def test_suites_are_named_by_their_shipped_name():
    from agents.suites import load, shipped

    assert "random-200" in shipped() and len(load("random-200")) == 200
    with pytest.raises(ValueError, match="nor a shipped suite"):
        load("random-2000")


def test_field_spacing_that_cannot_fit_is_refused_by_name():
    with pytest.raises(ValueError, match="field_spacing 0.001 makes a shaping grid"):
        SweeperEnv(field_spacing=0.001)  # raised MemoryError (200 TiB)


def test_evaluate_reads_the_algorithm_from_the_model():
    done = run_module("agents.evaluate", "--agent", "td3", "--task", "O-A", "--pretrained", "--episodes", "1")
    assert done.returncode == 2 and "is a PPO model; use --agent ppo" in done.stderr  # picked the PPO zip, then crashed
    done = run_module("agents.evaluate", "--agent", "sac", "--model", "agents/pretrained/O-A.zip", "--episodes", "1")
    assert done.returncode == 2 and "is a PPO model; evaluate it with --agent ppo" in done.stderr  # a raw TypeError


def test_a_model_without_its_settings_is_evaluated_with_a_warning(tmp_path):
    import shutil

    bare = tmp_path / "O-B.zip"
    shutil.copy(ROOT / "agents" / "pretrained" / "O-B.zip", bare)  # without O-B.json: no speed limiter, silently
    done = run_module("agents.evaluate", "--agent", "ppo", "--model", str(bare), "--task", "O-B", "--episodes", "1")
    assert done.returncode == 0 and "has no run settings beside it" in done.stderr


@pytest.mark.parametrize("args,message", [
    (["--env-kwargs", "start_heading:(3.0,3.2)"], "--env-kwargs"),  # made the run folder, then a traceback
    (["--hyperparams", "gamma:2"], "gamma must be in (0, 1]"),
])
def test_train_refuses_settings_that_cannot_run_before_its_run_folder(args, message, tmp_path):
    done = subprocess.run([sys.executable, str(ROOT / "train.py"), "--out", str(tmp_path / "run"), "--no-progress", *args],
                          cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert done.returncode == 2 and message in done.stderr and "Traceback" not in done.stderr
    assert not (tmp_path / "run").exists()


def test_train_refuses_an_out_that_is_a_file(tmp_path):
    file = tmp_path / "taken"
    file.write_text("not a run")
    done = subprocess.run([sys.executable, str(ROOT / "train.py"), "--out", str(file)], cwd=tmp_path,
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 2 and "is a file" in done.stderr and "Traceback" not in done.stderr


def test_an_infinite_notice_time_starts_no_timer_thread(monkeypatch):
    """The yardstick worker sets NOTICE_S to infinity (no notices from the background); a Timer of an infinite
    interval raised OverflowError in its thread at every optimisation."""
    import math
    import threading

    from sweeper_env.env import optimum

    started = []
    monkeypatch.setattr(threading.Timer, "start", lambda self: started.append(self))
    monkeypatch.setattr(optimum, "NOTICE_S", math.inf)
    with optimum._notice("never said"):
        pass
    assert started == []
    monkeypatch.setattr(optimum, "NOTICE_S", 5.0)
    with optimum._notice("said after 5 s"):
        pass
    assert len(started) == 1 and started[0].interval == 5.0


@pytest.mark.parametrize("bounds", [(0.0, 0.0, 1e8, 1e8), (1e9, 1e9, 1e9 + 800, 1e9 + 800), (-2e6, 0.0, 0.0, 800.0)])
def test_scenes_beyond_the_precision_of_the_tolerances_are_refused_when_built(bounds):
    """A scene with bounds of 1e8 (or moved to 1e9) gave a false 'the goal is cut off' from the planner: a
    double's spacing there is far above the 1e-9 tolerances. It is refused when built, naming the limit."""
    from sweeper_env.scene import SceneError
    from sweeper_env.scene.model import MAX_COORDINATE, Scene

    with pytest.raises(SceneError, match="beyond 1e\\+06"):
        Scene(obstacles=(), bounds=bounds)
    # the limit itself is fine, and a double's spacing there is below the tolerances
    Scene(obstacles=(), bounds=(-MAX_COORDINATE, -MAX_COORDINATE, MAX_COORDINATE, MAX_COORDINATE))
    assert np.spacing(MAX_COORDINATE) < 1e-9


def test_a_scene_file_beyond_the_limit_is_refused_by_name(tmp_path):
    import json

    from sweeper_env.scene import SceneError, load_scene

    f = tmp_path / "far.json"
    f.write_text(json.dumps({"bounds": [0, 0, 1e8, 1e8], "obstacles": [{"type": "circle", "center": [5e7, 5e7],
                                                                        "radius": 100}]}))
    with pytest.raises(SceneError, match="bounds"):
        load_scene(f)


# -- runs lose nothing -----------------------------------------------------------------------------------


def _curve_steps(run: Path) -> list[int]:
    return [p["timesteps"] for p in json.loads((run / "eval" / "curve.json").read_text())]


def test_an_evaluation_interrupted_on_a_checkpoint_step_is_run_again_on_resume(tmp_path):
    """Evaluations and checkpoints fall on the same steps by default; a kill during the evaluation at step S
    (after S's checkpoint) lost that curve point for good, as the resume starts at S and evaluates next at
    S + eval_freq."""
    from test_reliability import finish, train

    run = tmp_path / "run"
    code, _, err = finish(train("--out", str(run), "--timesteps", "2048"))
    assert code == 0, err[-3000:]
    assert _curve_steps(run) == [0, 1024, 2048]
    curve = json.loads((run / "eval" / "curve.json").read_text())
    (run / "eval" / "curve.json").write_text(json.dumps(curve[:-1]))  # as if killed during step 2048's evaluation
    code, out, err = finish(train("--out", str(run), "--timesteps", "3072", "--resume"))
    assert code == 0, err[-3000:]
    assert "from step 2048" in out
    assert _curve_steps(run) == [0, 1024, 2048, 3072]


def test_a_damaged_curve_does_not_reset_the_best_models_rank(tmp_path):
    from test_reliability import finish, train

    run = tmp_path / "run"
    code, _, err = finish(train("--out", str(run), "--timesteps", "1024"))
    assert code == 0, err[-3000:]
    kept = json.loads((run / "best_model.json").read_text())
    assert kept["timesteps"] in _curve_steps(run)
    # a best model no later evaluation can beat (a ratio below any legal path's), then a damaged curve
    (run / "best_model.json").write_text(json.dumps({**kept, "success_rate": 1.0, "time_ratio_mean": 0.5}))
    best = (run / "best_model.zip").read_bytes()
    (run / "eval" / "curve.json").write_text("[{\"timesteps\": 0, ")
    code, _, err = finish(train("--out", str(run), "--timesteps", "2048", "--resume"))
    assert code == 0, err[-3000:]
    assert "unreadable" in err and _curve_steps(run)[0] == 1024  # the curve starts again at the resume step
    assert (run / "best_model.zip").read_bytes() == best  # and a worse model did not take the best's place


def test_a_folder_of_a_run_that_died_before_its_first_checkpoint_is_refused_not_mixed(tmp_path):
    from test_reliability import finish, train

    run = tmp_path / "run"
    (run / "eval").mkdir(parents=True)  # what a run killed after its first evaluation, before a checkpoint, leaves
    (run / "config.json").write_text(json.dumps({"task": "O-A", "seed": 0}))
    (run / "eval" / "curve.json").write_text(json.dumps([{"timesteps": 0, "success_rate": 0.0, "time_ratio_mean": -1}]))
    code, _, err = finish(train("--out", str(run), "--timesteps", "1024"))
    assert code == 2 and "stopped before its first checkpoint" in err, err[-2000:]
    assert _curve_steps(run) == [0]  # untouched
    code, _, err = finish(train("--out", str(run), "--timesteps", "1024", "--resume"))
    assert code == 2 and "no checkpoint" in err


def test_ctrl_c_during_the_imitation_saves_the_clone_and_resume_goes_on_from_it(tmp_path):
    """Ctrl-C during the warm start (21-80 min on the random task) gave a raw traceback and saved nothing."""
    import signal

    run = tmp_path / "run"
    root = Path(__file__).resolve().parent.parent
    cmd = [sys.executable, str(root / "train.py"), "--task", "O-A", "--n-envs", "2", "--eval-episodes", "1",
           "--eval-freq", "1024", "--checkpoint-freq", "1024", "--no-progress", "--no-tracker", "--out", str(run),
           "--timesteps", "1024"]
    proc = subprocess.Popen(cmd + ["--imitation", "episodes:3", "dagger_rounds:200", "dagger_episodes:1"], cwd=root,
                            text=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    for line in proc.stdout:  # the first cloning is done; the DAgger rounds go on for minutes
        if "behaviour cloning of the tracker" in line:
            break
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 130, err[-3000:]
    assert "SIGINT during the imitation warm start: saved the policy cloned so far" in err
    assert "Traceback" not in err
    assert (run / "checkpoints" / "rl_model_0_steps.zip").exists() and (run / "model.zip").exists()
    assert json.loads((run / "config.json").read_text())["imitation_interrupted"] is True
    done = subprocess.run(cmd + ["--resume"], cwd=root, text=True, capture_output=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "from step 0" in done.stdout and "DAgger" not in done.stdout  # PPO from the clone, no new cloning
    assert json.loads((run / "evaluation.json").read_text())["timesteps"] >= 1024
    assert json.loads((run / "config.json").read_text())["imitation_interrupted"] is True
