"""Reliability: bad input is refused by name, the optimum cache survives damage, runs survive signals.

Each test is the regression test of a case in the reliability issue: a scene that lost a corner, a
misspelt key, a damaged cache entry, a run stopped by a signal, a flag that was silently misread.
"""

import json
import math
import os
import re
import signal
import subprocess
import sys
import threading
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
import shapely

from independent import assert_legal
from sweeper_env.env import SweeperEnv, optimum
from sweeper_env.planner import Planner, PlanningError
from sweeper_env.planner.__main__ import main as planner_cli
from sweeper_env.scene import Polygon, Scene, SceneError, default_scene, load_scene, scene_from_dict

ROOT = Path(__file__).resolve().parent.parent
SQUARE = [[60, 60], [140, 60], [140, 140], [60, 140]]


def one_obstacle(obstacle: dict, **extra) -> dict:
    return {"bounds": [0, 0, 200, 200], "obstacles": [{"id": 3, "name": "box", **obstacle}], **extra}


# -- scenes -----------------------------------------------------------------------------------------------

@pytest.mark.parametrize("vertices", [
    SQUARE + [SQUARE[0]],                                    # a closed ring, as GeoJSON and shapely write it
    SQUARE[:2] + [SQUARE[1]] + SQUARE[2:],                   # a vertex given twice
    SQUARE[:2] + [[140, 60 + 1e-12]] + SQUARE[2:] + [[60, 60]],  # a near-repeat, and closed
    SQUARE[::-1] + [SQUARE[-1]],                             # clockwise and closed
])
def test_closed_rings_and_repeated_vertices_keep_every_corner(vertices):
    scene = scene_from_dict(one_obstacle({"type": "polygon", "vertices": vertices}))
    stored = scene.obstacles[0].vertices
    assert len(stored) == 4 and sorted(map(tuple, stored.tolist())) == sorted(map(tuple, SQUARE))
    path = Planner(scene).shortest((20, 100), (180, 100))
    assert_legal(scene, path, (20, 100), (180, 100))
    # measured against the square as written, not as stored: the path keeps the clearance from it
    true_square = shapely.Polygon(vertices)
    assert shapely.distance(true_square, shapely.points(path.sample(0.25))).min() >= 10 - 1e-6


@pytest.mark.parametrize("vertices, message", [
    (SQUARE[:1] + [[180, 60]] + SQUARE[1:], r"doubles back at vertex 1 \(180, 60\)"),  # a spike
    (SQUARE + [SQUARE[1], [100, 50]], r"vertex 4 \(140, 60\) repeats vertex 1"),
    (SQUARE[:2] + [[100, 100]] + SQUARE[2:], r"not convex at vertex 2 \(100, 100\)"),
    ([[60, 60], [60, 60], [140, 60], [60, 60]], "at least three vertices"),
    ([[60, 60], ["140", 60], [140, 140]], "must be numbers"),
    ([[60, 60], [True, 60], [140, 140]], "must be numbers"),
])
def test_bad_polygons_are_refused_naming_the_vertex(vertices, message):
    with pytest.raises(SceneError, match=message) as info:
        scene_from_dict(one_obstacle({"type": "polygon", "vertices": vertices}))
    assert "obstacle 3 (box)" in str(info.value)


@pytest.mark.parametrize("data, message", [
    ({"robot": {"min_turn_raduis": 5}}, r"unknown robot keys \['min_turn_raduis'\]; robot keys are \['max_speed', 'min_turn_radius'\]"),
    ({"colour": "red"}, r"unknown scene keys \['colour'\]; scene keys are \['version', "),
    ({"obstacles": [{"type": "circle", "centre": [50, 50], "radius": 5}]}, r"unknown keys \['centre'\]; a circle takes"),
    ({"obstacles": [{"type": "polygon", "vertex": SQUARE}]}, r"unknown keys \['vertex'\]"),
    ({"version": 3}, r"'version' 3 is not supported; this sweeper-env reads versions \[1, 2\]"),
    ({"version": "1"}, "not supported"),
    ({"clearance": "10"}, "'clearance' must be a finite number > 0, got '10'"),
    ({"clearance": 0}, "'clearance' must be a finite number > 0"),  # with 0 every path went through obstacles
    ({"robot": {"max_speed": 0}}, "'max_speed' must be a finite number > 0"),
    ({"bounds": [0, 0, float("nan"), 10]}, "'bounds' must be"),
    ({"points": {"O": ["1", 2]}}, "point O must be two finite numbers"),
    ({"obstacles": [{"id": 1, "type": "circle", "center": [50, 50], "radius": 5},
                    {"id": 1, "type": "circle", "center": [150, 50], "radius": 5}]}, "share the id 1"),
    ({"obstacles": [{"type": "circle", "center": [50, 50], "radius": True}]}, "radius must be positive"),
])
def test_scene_schema_refuses_what_it_does_not_know(data, message):
    with pytest.raises(SceneError, match=message):
        scene_from_dict(data)


def test_scene_version_and_files(tmp_path):
    assert scene_from_dict({"version": 1}).obstacles == () and scene_from_dict({}).obstacles == ()
    assert json.loads((ROOT / "sweeper_env/scene/data/cumcm2012.json").read_text())["version"] == 1
    f = tmp_path / "s.json"
    f.write_text('{"clearance": 10, "clearance": 20}')
    with pytest.raises(SceneError, match=f"{f.name}.*'clearance' appears twice"):
        load_scene(f)
    f.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(SceneError, match="cannot be read as text"):
        load_scene(f)
    with pytest.raises(SceneError, match="cannot be read"):
        load_scene(tmp_path)


def test_scenes_built_in_code_obey_the_file_rules():
    assert len(Polygon(np.array(SQUARE + [SQUARE[0]], float), id=1).vertices) == 4
    with pytest.raises(SceneError, match="'bounds' must be"):
        Scene(obstacles=(), bounds=(0, 0, -1, 1))
    with pytest.raises(SceneError, match="expected an Obstacle"):
        Scene(obstacles=("square",))
    with pytest.raises(SceneError, match="point O"):
        Scene(obstacles=(), points={"O": (1, 2, 3)})


# -- planner and its command line -------------------------------------------------------------------------

def test_planner_refuses_what_it_cannot_plan(planner):
    with pytest.raises(ValueError, match="at least two waypoints"):
        planner.tour([(0, 0)])  # it returned an 803-unit loop
    with pytest.raises(ValueError, match="waypoints 1 and 2 coincide"):
        planner.tour([(0, 0), (300, 300), (300, 300)])
    for heading in (math.nan, math.inf, "1.5", True):
        with pytest.raises(ValueError, match="heading_rad must be None or a finite angle"):
            planner.shortest((20, 20), (300, 300), heading)
    with pytest.raises(ValueError, match="arcs_per_turn must be a whole number >= 1"):
        planner.fastest((0, 0), (300, 300), arcs_per_turn=0)
    with pytest.raises(TypeError, match="expected a Scene"):
        Planner("cumcm2012.json")
    with pytest.raises(SceneError, match="needs clearance >= min_turn_radius"):  # its corner arcs were radius 5
        Planner(scene_from_dict({"clearance": 5}))
    with pytest.raises(SceneError, match="start must be two finite numbers"):
        planner.shortest(("0", 0), (300, 300))
    # a far-off multiple of 2 pi is the same heading
    far = planner.shortest((20, 20), (300, 300), 1.2 + 2e6 * math.pi).length
    assert far == pytest.approx(planner.shortest((20, 20), (300, 300), 1.2).length, abs=1e-6)


def test_one_obstacle_scene_is_planned_around():
    scene = scene_from_dict(one_obstacle({"type": "circle", "center": [100, 100], "radius": 10}))
    path = Planner(scene).shortest((20, 20), (180, 180))
    assert_legal(scene, path, (20, 20), (180, 180))


@pytest.mark.parametrize("argv, message", [
    (["--kinds", ""], "must each name at least one item"),
    (["--kinds", "shortest,bogus"], r"unknown --kinds \['bogus'\]"),
    (["--tasks", "O-A-A", "--kinds", "shortest"], "waypoints 1 and 2 coincide"),
    (["--from", "20,20", "--to", "300,300", "--tasks", "O-B"], "leave out --tasks"),
    (["--tasks", "O-A", "--kinds", "shortest", "--plot", "/nonexistent/x.png"], "--plot /nonexistent/x.png: the folder /nonexistent does not exist"),
    (["--heading", "nan"], "argument --heading: expected a finite heading"),
    (["--from", "inf,2", "--to", "3,4"], "argument --from: expected two finite numbers"),
])
def test_planner_cli_refuses_bad_arguments(argv, message, capsys):
    try:
        code = planner_cli(argv)
    except SystemExit as exc:  # argparse's own refusals
        code = exc.code
    assert code == 2
    assert re.search(message, capsys.readouterr().err)


# -- env (the other half of the issue: regressions of what the env validates) -----------------------------

FAST = dict(optimal_time="shortest", start_heading=1.2)


@pytest.mark.parametrize("kwargs", [dict(shaping=math.nan), dict(penalty=math.inf), dict(goal_tolerance=50),
                                    dict(terminate_on_violation=1), dict(n_rays=-1), dict(start_heading="north")])
def test_env_options_are_validated(kwargs):
    with pytest.raises(ValueError, match=next(iter(kwargs))):
        SweeperEnv(**{**FAST, **kwargs})


def test_env_actions_and_episode_ends():
    env = SweeperEnv(**FAST)
    env.reset(seed=0)
    for action in ([np.nan, 0.0], [1j, 0.0], "ab", [0.0, 0.0, 0.0], [True, False]):
        with pytest.raises(ValueError, match="action"):
            env.step(np.array(action))
    env.reset(options={"start": (300, 20), "heading": -math.pi / 2})  # 20 above the bottom wall
    for _ in range(100):
        *_, terminated, truncated, info = env.step(np.array([1.0, 0.0]))
        if terminated or truncated:
            break
    assert info["cause"] == "out_of_bounds"
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(np.array([0.0, 0.0]))
    with pytest.raises(PlanningError, match="reset: start heading"):
        env.reset(options={"start": (2, 300), "heading": math.pi})  # facing the wall 2 away


def test_random_task_draws_and_gives_up():
    env = SweeperEnv(task="random", optimal_time="shortest")
    for seed in range(5):
        _, info = env.reset(seed=seed, options={"start": (20, 20)})
        assert math.dist(info["start"], info["goal"]) >= 50
    full = scene_from_dict({"bounds": [0, 0, 100, 100], "obstacles": [{"type": "polygon", "vertices": [
        [0, 0], [100, 0], [100, 100], [0, 100]]}]})
    with pytest.raises(SceneError, match="random task: no legal start and goal"):
        SweeperEnv(task="random", scene=full, optimal_time="shortest").reset(seed=0)


# -- the optimum cache ------------------------------------------------------------------------------------

def fresh_entry(folder: Path) -> tuple:
    """(scene, O-A points, their optimum, its entry file) after computing it fresh into the cache ``folder``
    (which SWEEPER_ENV_CACHE must name)."""
    optimum._fastest_cached.cache_clear()
    scene = default_scene()
    points = [scene.point("O"), scene.point("A")]
    fresh = optimum.fastest(scene, points, None)
    (file,) = folder.glob("fastest-*.json")
    return scene, points, fresh, file


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """An empty cache folder, and the O-A optimum's entry in it computed fresh."""
    monkeypatch.setenv("SWEEPER_ENV_CACHE", str(tmp_path))
    monkeypatch.setattr(optimum, "DISK_MIN_S", 0.0)  # O-A is quick: keep its entry on disk all the same
    yield fresh_entry(tmp_path)
    optimum._fastest_cached.cache_clear()


def read_again(scene, points):
    optimum._fastest_cached.cache_clear()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = optimum.fastest(scene, points, None)
    return result, [w for w in caught if issubclass(w.category, optimum.CacheWarning)]


def edited(entry: dict, change, checksum: bool) -> bytes:
    change(entry["payload"])
    if checksum:  # an edit that also recomputes the checksum must fail the consistency checks
        entry["checksum"] = optimum._checksum(entry["key"], entry["query"], entry["payload"])
    return json.dumps(entry).encode()


@pytest.mark.parametrize("damage", [
    lambda e: b"\x00\xffbinary garbage", lambda e: b"{}", lambda e: b"[]", lambda e: b"null",
    lambda e: json.dumps(e).encode()[:100],
    lambda e: edited(e, lambda p: p.update(time=1.0), checksum=False),
    lambda e: edited(e, lambda p: p.update(time=1.0), checksum=True),
    lambda e: edited(e, lambda p: p.update(start_heading=math.pi), checksum=True),
    lambda e: edited(e, lambda p: p["pieces"].pop(), checksum=True),
    lambda e: json.dumps({**e, "key": "another"}).encode(),
], ids=["binary", "{}", "[]", "null", "truncated", "time", "time+checksum", "heading+checksum", "piece+checksum",
        "key"])
def test_damaged_cache_entries_are_recomputed_and_rewritten(cache, damage):
    scene, points, fresh, file = cache
    file.write_bytes(damage(json.loads(file.read_text())))
    result, caught = read_again(scene, points)
    assert result == fresh
    assert len(caught) == 1 and str(file) in str(caught[0].message) and "\n" not in str(caught[0].message)
    assert read_again(scene, points) == (fresh, [])  # rewritten whole


def test_reset_survives_a_corrupt_entry(cache):
    scene, points, fresh, file = cache
    file.write_bytes(b"null")  # every reset crashed on this, forever
    optimum._fastest_cached.cache_clear()
    with pytest.warns(optimum.CacheWarning, match="unusable"):
        _, info = SweeperEnv(optimal_time="shortest").reset(seed=0)
    assert info["start_heading"] == pytest.approx(fresh["start_heading"], abs=1e-12)


def test_cache_reads_only_regular_files(cache, tmp_path):
    scene, points, fresh, file = cache
    file.unlink()
    os.mkfifo(file)
    reader = threading.Thread(target=lambda: read_again(scene, points), daemon=True)
    reader.start()
    reader.join(timeout=60)
    assert not reader.is_alive(), "reading a FIFO in the cache blocked"
    assert file.is_file() and read_again(scene, points) == (fresh, [])
    outside = tmp_path / "elsewhere.txt"
    outside.write_text("not the cache's")
    file.unlink()
    file.symlink_to(outside)
    result, caught = read_again(scene, points)
    assert result == fresh and "symbolic link" in str(caught[0].message)
    assert not file.is_symlink() and outside.read_text() == "not the cache's"


WRITER = """
import sys, warnings
from sweeper_env.env import optimum
from sweeper_env.scene import default_scene
warnings.simplefilter("error", optimum.CacheWarning)  # any damaged entry seen fails this process
optimum.DISK_MIN_S = 0.0  # every answer goes to disk, however quick
scene = default_scene()
entry = dict(zip(("key", "query", "payload"), __import__("json").loads(sys.argv[1])))
file = optimum._cache_dir() / f"fastest-{entry['key']}.json"
for _ in range(150):
    optimum._store(file, entry["key"], entry["query"], entry["payload"])
    assert optimum._load(file, entry["key"], entry["query"], scene) == entry["payload"]
for goal in ((300, 300), (100, 700), (700, 640), (400, 50)):
    optimum.fastest(scene, [(0, 0), goal], None)
"""


def test_processes_filling_the_cache_together_never_corrupt_it(cache, tmp_path):
    scene, points, fresh, file = cache
    entry = json.loads(file.read_text())
    arg = json.dumps([entry["key"], entry["query"], entry["payload"]])
    env = {**os.environ, "SWEEPER_ENV_CACHE": str(tmp_path)}
    procs = [subprocess.Popen([sys.executable, "-c", WRITER, arg], cwd=ROOT, env=env, stderr=subprocess.PIPE, text=True)
             for _ in range(3)]
    for p in procs:
        assert p.wait(timeout=300) == 0, p.stderr.read()[-2000:]
    assert not list(tmp_path.glob(".*tmp")), "a temporary file was left behind"
    entries = sorted(tmp_path.glob("fastest-*.json"))
    assert len(entries) == 4  # O-A (the fixture's and theirs) and three more goals
    for f in entries:
        stored = json.loads(f.read_text())
        assert optimum._load(f, stored["key"], stored["query"], scene) == stored["payload"]


# -- train.py ---------------------------------------------------------------------------------------------

def test_train_flags_are_validated(capsys):
    import train

    for flag, value in (("--timesteps", "0"), ("--timesteps", "-5"), ("--n-envs", "0"), ("--eval-freq", "0"),
                        ("--seed", "-1"), ("--eval-episodes", "x")):
        with pytest.raises(SystemExit) as exc:
            train.parse_args([flag, value])  # --timesteps 0 trained the YAML's 300,000, -5 nothing, exit 0
        assert exc.value.code == 2 and f"argument {flag}:" in capsys.readouterr().err


def test_sigterm_is_only_recorded_while_training():
    import train

    before = signal.getsignal(signal.SIGTERM)
    with train.SignalStop() as stop:
        signal.raise_signal(signal.SIGTERM)
        assert stop.signum == signal.SIGTERM
        assert signal.getsignal(signal.SIGTERM) is before  # a second signal acts at once
    assert signal.getsignal(signal.SIGTERM) is before and train.SIGNAL_EXIT[signal.SIGTERM] == 143


TRAIN = ["--task", "O-A", "--n-envs", "2", "--eval-episodes", "1", "--eval-freq", "1024", "--checkpoint-freq", "1024",
         "--no-progress", "--no-tracker", "--no-imitation"]


def train(*args, cwd=ROOT, env=None) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, str(ROOT / "train.py"), *TRAIN, *args], cwd=cwd, env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def finish(proc: subprocess.Popen, timeout: float = 600) -> tuple[int, str, str]:
    out, err = proc.communicate(timeout=timeout)
    return proc.returncode, out, err


def wait_for(file: Path, proc: subprocess.Popen, timeout: float = 300) -> None:
    """Poll until ``file`` exists (bounded), failing early if the run ends first."""
    end = time.monotonic() + timeout
    while not file.exists():
        assert proc.poll() is None, f"the run ended before writing {file}: {proc.communicate()}"
        assert time.monotonic() < end, f"no {file} after {timeout} s"
        time.sleep(0.2)


def state(run: Path) -> tuple[set[str], list[int]]:
    """The run's checkpoint files and its learning curve's steps."""
    points = json.loads((run / "eval" / "curve.json").read_text())
    return {f.name for f in (run / "checkpoints").iterdir()}, [p["timesteps"] for p in points]


def test_killed_and_interrupted_runs_lose_nothing(tmp_path):
    run = tmp_path / "run"
    ckpt = run / "checkpoints"
    first = train("--out", str(run), "--timesteps", "100000")
    wait_for(ckpt / "rl_model_3072_steps.zip", first)
    first.kill()  # SIGKILL: only what is on disk survives
    first.wait()
    files, evals = state(run)
    steps = sorted(int(f.split("_")[2]) for f in files if f.endswith("_steps.zip"))
    newest, previous = ckpt / f"rl_model_{steps[-1]}_steps.zip", steps[-2]
    newest.write_bytes(newest.read_bytes()[: newest.stat().st_size // 2])  # a truncated latest checkpoint

    second = train("--out", str(run), "--timesteps", "100000", "--resume")
    wait_for(ckpt / f"rl_model_{previous + 2048}_steps.zip", second)
    second.send_signal(signal.SIGINT)
    code, out, err = finish(second)
    assert code == 130, err[-3000:]
    # the kill may also have come between the newest checkpoint's model and normalisation files
    assert re.search(f"rl_model_{steps[-1]}_steps.zip (does not load|has no normalisation)", err)
    assert f"from step {previous}" in out
    stopped = int(re.search(r"SIGINT at step (\d+): saved", err).group(1))
    assert stopped >= previous + 2048
    files2, evals2 = state(run)
    assert files <= files2 and {f"rl_model_{stopped}_steps.zip", f"rl_model_vecnormalize_{stopped}_steps.pkl"} <= files2
    assert (run / "model.zip").exists() and (run / "vecnormalize.pkl").exists()
    # the history kept every point up to the step it resumed from, then went on from there
    assert evals2[: sum(t <= previous for t in evals)] == [t for t in evals if t <= previous]
    assert evals2 == sorted(set(evals2)) and evals2[-1] > previous

    code, out, err = finish(train("--out", str(run), "--timesteps", str(stopped + 2048), "--resume"))
    assert code == 0, err[-3000:]
    assert f"from step {stopped}" in out
    files3, evals3 = state(run)
    assert files2 <= files3 and evals3[: len(evals2)] == evals2 and evals3[-1] >= stopped + 2048
    assert json.loads((run / "evaluation.json").read_text())["timesteps"] >= stopped + 2048


def test_resume_refuses_other_settings(tmp_path):
    run = tmp_path / "run"
    code, _, err = finish(train("--out", str(run), "--timesteps", "1024"))
    assert code == 0, err[-3000:]
    for args, what in ((["--task", "O-B"], "task: the run has 'O-A'"), (["--env-kwargs", "shaping:0.5"], "env_kwargs"),
                       (["--seed", "3"], "seed")):
        code, _, err = finish(train("--out", str(run), "--timesteps", "2048", "--resume", *args))
        assert code == 2 and what in err and "--allow-mismatch" in err
    code, out, err = finish(train("--out", str(run), "--timesteps", "2048", "--resume", "--allow-mismatch",
                                  "--env-kwargs", "shaping:0.5"))
    assert code == 0 and "from step 1024" in out and "resuming with other settings" in err
    config = json.loads((run / "config.json").read_text())
    assert config["env_kwargs"]["shaping"] == 0.5 and "shaping" not in config["previous"]["env_kwargs"]


def test_refused_runs_leave_no_folder_and_tensorboard_is_optional(tmp_path):
    for bad in (["--env-kwargs", "shaping:nan"], ["--hyperparams", "learning_rat:0.1"], ["--imitation", "episode:3"]):
        code, _, err = finish(train("--timesteps", "1024", *bad, cwd=tmp_path))
        assert code == 2 and bad[0] in err
        assert not (tmp_path / "runs").exists()  # nothing to shift the next default run's number
    shadow = tmp_path / "shadow" / "tensorboard"
    shadow.mkdir(parents=True)
    (shadow / "__init__.py").write_text("raise ImportError('tensorboard hidden by the test')\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(shadow.parent), os.environ.get("PYTHONPATH", "")])}
    code, _, err = finish(train("--timesteps", "1024", cwd=tmp_path, env=env))
    assert code == 0, err[-3000:]
    assert [line for line in err.splitlines() if "tensorboard" in line.lower()] == [
        "warning: tensorboard is not installed: training without TensorBoard logs (pip install tensorboard)"]
    run = tmp_path / "runs" / "O-A-ppo-seed0"  # the first free name, not -2
    assert (run / "model.zip").exists() and not (run / "tb").exists()


def test_only_slow_answers_go_to_disk_and_a_slow_one_says_so(tmp_path, monkeypatch, capsys):
    """A quick answer stays in the process (no file per random episode); one still running after NOTICE_S
    prints one line naming the query."""
    monkeypatch.setenv("SWEEPER_ENV_CACHE", str(tmp_path))
    scene = default_scene()
    optimum._fastest_cached.cache_clear()
    monkeypatch.setattr(optimum, "DISK_MIN_S", 1e9)
    monkeypatch.setattr(optimum, "NOTICE_S", 1e9)  # an answer under the notice time, however loaded the machine
    optimum.fastest(scene, [(0, 0), (300, 300)], None)
    assert not list(tmp_path.glob("fastest-*.json"))
    assert "optimising" not in capsys.readouterr().err
    optimum._fastest_cached.cache_clear()
    monkeypatch.setattr(optimum, "DISK_MIN_S", 0.0)
    monkeypatch.setattr(optimum, "NOTICE_S", 0.0)
    optimum.fastest(scene, [(0, 0), (100, 700)], None)
    assert len(list(tmp_path.glob("fastest-*.json"))) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "optimising the fastest path through [(0.0, 0.0), (100.0, 700.0)]" in err
    optimum._fastest_cached.cache_clear()
    optimum.fastest(scene, [(0, 0), (100, 700)], 0.5)
    assert "optimising the fastest path through [(0.0, 0.0), (100.0, 700.0)] from heading 0.500 rad" in capsys.readouterr().err
    optimum._fastest_cached.cache_clear()


def test_reachable_agrees_with_shortest_from_poses_up_close():
    """``Planner.reachable`` (the random heading draw's check, which builds no path) is True exactly where
    ``shortest`` returns a path and False where it raises: on poses beside walls and margins, facing every way,
    where one or both turning circles are cut."""
    scene = default_scene()
    planner = Planner(scene)
    rng = np.random.default_rng(21)
    goal = scene.point("C")
    answers = []
    while len(answers) < 120:
        p = rng.uniform(0, 800, 2)
        c = scene.clearance_at(p[None])[0]
        near_wall = min(p.min(), 800 - p.max()) < 15
        if c < scene.clearance or not (c < scene.clearance + 12 or near_wall):
            continue
        h = float(rng.uniform(-math.pi, math.pi))
        try:
            planner.shortest(p, goal, h)
            found = True
        except PlanningError:
            found = False
        assert planner.reachable(p, goal, h) == found, (p, h)
        answers.append(found)
    assert 5 <= sum(answers) < len(answers) - 5  # both answers were tested
    assert planner.reachable((0, 0), goal) and not planner.reachable(goal, goal)
