"""Scene distributions: a seeded scene at every reset, each valid, each episode with a legal yardstick.

Scenes and paths are checked independently of the code that made them: shapely distances between the
obstacles' raw outlines, and dense samples of every returned path (tests/independent.py).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
import shapely

import sweeper_env  # noqa: F401  (registers the ids)
from sweeper_env.env import SweeperEnv
from sweeper_env.env.vector import SweeperVectorEnv, make_vector_env
from sweeper_env.planner import planner_for
from sweeper_env.scene import (HELD_OUT_SEED, SCENE_DISTRIBUTIONS, SceneDistribution, SceneError, load_scene,
                               random_scene, save_scene, scene_to_dict)

from independent import assert_legal, shapely_obstacles


def shapes(scene):
    """Each obstacle as one shapely geometry (a polygon, or a disc buffered finely), from its raw data."""
    out = []
    for kind, shape in shapely_obstacles(scene):
        out.append(shape if kind == "polygon" else shapely.Point(shape[0]).buffer(shape[1], 256))
    return out


def check_scene(scene, dist: SceneDistribution):
    """The distribution's promises, measured with shapely: obstacles inside the bounds, convex and valid,
    each pair's margins at least min_gap apart, each margin min_gap from the walls."""
    lo, hi = dist.n_obstacles
    assert lo <= len(scene.obstacles) <= hi
    geoms = shapes(scene)
    x0, y0, x1, y1 = scene.bounds
    square = shapely.box(x0, y0, x1, y1).exterior
    # a disc's buffer is inscribed: its distances read up to r (1 - cos(pi / 1024)) long, 5e-4 for r = 100
    slack = 1e-3
    for g in geoms:
        assert g.is_valid and abs(g.convex_hull.area - g.area) <= 1e-6 * g.area
        minx, miny, maxx, maxy = g.bounds
        assert x0 <= minx and y0 <= miny and maxx <= x1 and maxy <= y1
        assert g.distance(square) >= scene.clearance + dist.min_gap - slack
    for i in range(len(geoms)):
        for j in range(i + 1, len(geoms)):
            assert geoms[i].distance(geoms[j]) >= 2 * scene.clearance + dist.min_gap - slack


def test_200_drawn_scenes_are_valid_and_their_episodes_have_legal_paths():
    """200 seeded scenes (150 of the default distribution, 50 dense), an episode on each: the scene keeps its
    promises, and the episode's shortest path from its start pose, and every tenth episode's fastest path
    (the yardstick), is legal by shapely distances, curvature and bounds."""
    envs = {"random": SweeperEnv(task="scenes"), "random-dense": SweeperEnv(task="scenes-dense")}
    seen = set()
    for k in range(200):
        name = "random" if k < 150 else "random-dense"
        env = envs[name]
        _, info = env.reset(seed=k, options={"scene_seed": HELD_OUT_SEED + 7 * k})
        scene, ep = env.scene, env.episode
        assert info["scene_seed"] == HELD_OUT_SEED + 7 * k and scene.name == f"{name}-{HELD_OUT_SEED + 7 * k}"
        seen.add(scene.name)
        check_scene(scene, SCENE_DISTRIBUTIONS[name])
        start, goal = ep.points
        assert scene.clearance_at(np.array([start, goal])).min() >= scene.clearance - 1e-9
        path = planner_for(scene).shortest(start, goal, ep.heading)
        assert_legal(scene, path, start, goal, ep.heading)
        free = planner_for(scene).shortest(start, goal)  # heading free: the shaping potential's value at the start
        assert free.length <= path.length + 1e-6
        assert abs(ep.start_distance - free.length) <= env.config.field_spacing * math.sqrt(2)  # bilinear between
        if k % 10 == 0:
            from sweeper_env.planner.path import Path

            fastest = Path.from_dicts(ep.optimum["pieces"])
            assert_legal(scene, fastest, start, goal, ep.heading)
            assert ep.optimum["time"] >= path.length / scene.max_speed - 1e-6
    assert len(seen) == 200


def test_the_drawn_scenes_vary_in_count_size_and_kind():
    dist = SCENE_DISTRIBUTIONS["random"]
    scenes = [dist.draw(s) for s in range(60)]
    counts = {len(s.obstacles) for s in scenes}
    assert counts == set(range(dist.n_obstacles[0], dist.n_obstacles[1] + 1))
    names = {o.name for s in scenes for o in s.obstacles}
    assert {"polygon", "rectangle", "circle"} <= names
    only_discs = SceneDistribution(kinds=(0, 0, 1)).draw(3)
    assert {o.type_name for o in only_discs.obstacles} == {"circle"}


def test_a_scene_seed_replays_the_scene_and_the_episode():
    env = gym.make("sweeper_env/SweeperScenes-v0")
    obs1, info1 = env.reset(seed=5, options={"scene_seed": 1_000_123})
    scene1 = scene_to_dict(env.unwrapped.scene)
    env.reset(seed=6)  # another scene in between
    assert env.unwrapped.scene.name != scene1["name"]
    obs2, info2 = env.reset(seed=5, options={"scene_seed": 1_000_123})
    assert scene_to_dict(env.unwrapped.scene) == scene1
    assert np.array_equal(obs1, obs2) and np.array_equal(info1["start"], info2["start"])
    assert info1["scene_seed"] == info2["scene_seed"] == 1_000_123


def test_training_draws_scene_seeds_below_the_held_out_range():
    env = SweeperEnv(task="scenes")
    seeds = {env.reset(seed=s)[1]["scene_seed"] for s in range(30)}
    assert len(seeds) == 30 and all(0 <= s < HELD_OUT_SEED for s in seeds)
    # the CUMCM scene's envs report no scene seed
    assert SweeperEnv(task="random").reset(seed=0)[1]["scene_seed"] == -1


_CHILD = """
import hashlib, json, sys
import gymnasium as gym, numpy as np
import sweeper_env
from sweeper_env.scene import scene_to_dict
env = gym.make("sweeper_env/SweeperScenes-v0")
obs, info = env.reset(seed=int(sys.argv[1]))
rows = [obs.tobytes()]
for t in range(40):
    obs, r, term, trunc, info = env.step(np.array([0.6, 0.3 * np.sin(t)], np.float32))
    rows.append(obs.tobytes() + np.float64(r).tobytes())
    if term or trunc:
        break
scene = json.dumps(scene_to_dict(env.unwrapped.scene), sort_keys=True)
print(hashlib.sha256(scene.encode()).hexdigest(), hashlib.sha256(b"".join(rows)).hexdigest(), info["scene_seed"])
"""


def test_the_same_seed_gives_the_same_scene_and_episode_across_processes():
    runs = [subprocess.run([sys.executable, "-c", _CHILD, "11"], capture_output=True, text=True, check=True).stdout
            for _ in range(2)]
    assert runs[0] == runs[1] and len(runs[0].split()) == 3
    other = subprocess.run([sys.executable, "-c", _CHILD, "12"], capture_output=True, text=True, check=True).stdout
    assert other.split()[0] != runs[0].split()[0]


@pytest.mark.parametrize("make", [lambda: SCENE_DISTRIBUTIONS["random-dense"].draw(42), lambda: random_scene(30, 3)],
                         ids=["drawn", "random_scene"])
def test_save_scene_writes_a_file_that_loads_back_equal(tmp_path, make):
    scene = make()
    path = save_scene(scene, tmp_path / "scene.json")
    back = load_scene(path)
    assert back == scene and back.name == scene.name and len(back.obstacles) == len(scene.obstacles)
    for a, b in zip(back.obstacles, scene.obstacles):
        assert a.to_dict() == b.to_dict()
    assert json.loads(path.read_text())["version"] == 1
    # and the env runs on the file
    env = SweeperEnv(task="random", scene=path)
    env.reset(seed=0)
    assert env.scene == scene


def test_the_vector_env_gives_each_sub_env_its_own_scene_and_equals_single_envs():
    venv = gym.make_vec("sweeper_env/SweeperScenes-v0", num_envs=3, vectorization_mode="vector_entry_point")
    singles = [gym.make("sweeper_env/SweeperScenes-v0") for _ in range(3)]
    obs, info = venv.reset(seed=20)
    assert len(set(info["scene_seed"].tolist())) == 3
    for i, env in enumerate(singles):
        o, inf = env.reset(seed=20 + i)
        assert np.array_equal(o, obs[i]) and inf["scene_seed"] == info["scene_seed"][i]
    rng = np.random.default_rng(0)
    for _ in range(25):
        actions = rng.uniform(-1, 1, (3, 2)).astype(np.float32)
        obs, rew, term, trunc, _ = venv.step(actions)
        for i, env in enumerate(singles):
            if env.unwrapped._done:
                continue
            o, r, te, tr, _ = env.step(actions[i])
            assert np.array_equal(o, obs[i]) and r == rew[i]
    with pytest.raises(ValueError, match="world of its own"):
        SweeperVectorEnv(2, task="scenes")
    assert isinstance(make_vector_env(2, task="random"), SweeperVectorEnv)


def test_bad_scene_options_are_refused_by_name():
    with pytest.raises(SceneError, match="unknown scene_params.*'n_obstacle'"):
        SweeperEnv(task="scenes", scene_params={"n_obstacle": [3, 4]})
    with pytest.raises(ValueError, match="scene_params are the parameters of a scene distribution"):
        SweeperEnv(task="random", scene_params={"min_gap": 3})
    with pytest.raises(ValueError, match="task 'O-A' visits named points"):
        SweeperEnv(task="O-A", scene="random")
    with pytest.raises(SceneError, match="n_obstacles must be whole numbers"):
        SweeperEnv(task="scenes", scene_params={"n_obstacles": [5, 2]})
    with pytest.raises(SceneError, match="kinds must be 3 weights"):
        SceneDistribution(kinds=(0, 0, 0))
    with pytest.raises(SceneError, match="min_gap must be a number >= 0"):
        SceneDistribution(min_gap=float("nan"))
    with pytest.raises(SceneError, match="does not fit"):
        SceneDistribution(radius=(500, 600))
    crowded = SceneDistribution(n_obstacles=(60, 60), radius=(60, 80))
    with pytest.raises(SceneError, match="placed .* of 60 obstacles"):
        crowded.draw(0)
    env = SweeperEnv(task="random")
    with pytest.raises(ValueError, match="'scene_seed' needs a scene distribution"):
        env.reset(options={"scene_seed": 3})
    env = SweeperEnv(task="scenes")
    for bad in (-1, 2.5, True, "7"):
        with pytest.raises(ValueError, match="'scene_seed' must be a whole number"):
            env.reset(options={"scene_seed": bad})


def test_scene_params_change_the_distribution():
    env = SweeperEnv(task="scenes", scene_params={"n_obstacles": [3, 3], "kinds": [0, 1, 0], "min_gap": 40})
    env.reset(seed=1)
    scene = env.scene
    assert len(scene.obstacles) == 3 and {o.name for o in scene.obstacles} == {"rectangle"}
    check_scene(scene, env.config.scenes)
    assert env.config.replace(shaping=0.5).scenes == env.config.scenes  # a replaced config keeps the distribution


def test_per_goal_distances_equal_the_all_pairs_ones():
    """A drawn scene's potential (one Dijkstra per goal) gives the grid values of a fixed scene's (the all-pairs
    table), to float rounding."""
    from sweeper_env.planner.potential import GoalPotential

    for scene in (SCENE_DISTRIBUTIONS["random"].draw(9), SCENE_DISTRIBUTIONS["random-dense"].draw(10)):
        planner = planner_for(scene)
        rng = np.random.default_rng(1)
        goals = rng.uniform(0, 800, (40, 2))
        goals = goals[scene.clearance_at(goals) >= scene.clearance][:5]
        many = GoalPotential.many(planner.departures(8.0, all_pairs=True), goals)
        few = GoalPotential.many(planner.departures(8.0, all_pairs=False), goals)
        index = rng.integers(0, many[0].values.size, 300)
        for a, b in zip(many, few):
            va, vb = a.grid_values(index), b.grid_values(index)
            assert np.array_equal(np.isfinite(va), np.isfinite(vb)) and np.isfinite(va).sum() > 100
            ok = np.isfinite(va)
            assert np.allclose(va[ok], vb[ok], rtol=0, atol=1e-9)


def test_evaluate_runs_any_agent_on_a_scene_file_and_on_drawn_scene_queries(tmp_path, capsys):
    from agents.evaluate import main

    scene_file = save_scene(SCENE_DISTRIBUTIONS["random"].draw(77), tmp_path / "s.json")
    out = tmp_path / "summary.json"
    assert main(["--agent", "tracker", "--task", "random", "--scene", str(scene_file), "--episodes", "2",
                 "--env-kwargs", "near_penalty:0.5", "--json", str(out)]) == 0
    summary = json.loads(out.read_text())
    assert summary["episodes"] == 2 and summary["success_rate"] == 1.0
    queries = tmp_path / "q.json"
    from agents.suites import SUITES

    queries.write_text(json.dumps(json.loads((SUITES / "scenes-200.json").read_text())[:2]))
    assert main(["--agent", "tracker", "--queries", str(queries), "--json", str(out)]) == 0
    summary = json.loads(out.read_text())
    assert summary["task"] == "scenes" and summary["success_rate"] == 1.0 and summary["time_ratio_mean"] <= 1.01
    with pytest.raises(SystemExit):
        main(["--agent", "tracker", "--task", "random", "--queries", str(queries)])
    assert "names a scene seed per episode" in capsys.readouterr().err


def test_a_suite_on_drawn_scenes_is_checked_on_its_own_scenes(tmp_path):
    from agents.suites import SUITES, load, validate

    queries = load(SUITES / "scenes-200.json")
    assert len(queries) == 200 and all(q["scene_seed"] >= HELD_OUT_SEED for q in queries)
    assert len({q["scene_seed"] for q in queries}) == 200
    validate(queries[:20], "scenes-200")
    # a start inside an obstacle of the query's own scene (a point legal on the CUMCM scene) is refused
    scene = SCENE_DISTRIBUTIONS["random"].draw(queries[0]["scene_seed"])
    inside = scene.obstacles[0].bounding_box()
    bad = [{**queries[0], "start": list((inside[0] + inside[1]) / 2)}]
    with pytest.raises(ValueError, match="entry 0: start"):
        validate(bad, "bad.json")
    for entry, message in (({**queries[0], "scene_seed": -2}, "scene_seed must be a whole number"),
                           ({**queries[0], "scene_seed": 1.5}, "scene_seed must be a whole number")):
        (tmp_path / "q.json").write_text(json.dumps([entry]))
        with pytest.raises(ValueError, match=message):
            load(tmp_path / "q.json")
    (tmp_path / "q.json").write_text(json.dumps([queries[0], {k: v for k, v in queries[1].items() if k != "scene_seed"}]))
    with pytest.raises(ValueError, match="some entries name a scene_seed"):
        load(tmp_path / "q.json")


def test_the_scene_grid_draws_held_out_episodes(tmp_path, capsys):
    from agents.scene_grid import main

    out = tmp_path / "grid.png"
    assert main(["--agent", "tracker", "--rows", "1", "--cols", "2", "--out", str(out)]) == 0
    assert out.stat().st_size > 10_000 and "2 of 2 episodes reached the goal" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["--agent", "tracker", "--queries", "random-200", "--out", str(out)])
    assert "is on one scene" in capsys.readouterr().err


def test_a_reset_option_plays_one_episode_on_another_scene(tmp_path):
    from sweeper_env.scene import default_scene

    other = SCENE_DISTRIBUTIONS["random"].draw(1_000_050)
    path = save_scene(other, tmp_path / "other.json")
    env = gym.make("sweeper_env/SweeperRandom-v0")
    _, info = env.reset(seed=3, options={"scene": str(path)})
    assert env.unwrapped.scene == other and info["scene_seed"] == -1
    assert planner_for(other).shortest(*env.unwrapped.episode.points).length > 0
    env.reset(seed=4)
    assert env.unwrapped.scene == default_scene()  # the next episode is on the env's own scene again
    env.reset(seed=5, options={"scene": other})
    assert env.unwrapped.scene is other
    with pytest.raises(ValueError, match="visits the named points of its own scene"):
        SweeperEnv(task="O-A").reset(options={"scene": other})
    with pytest.raises(ValueError, match="other bounds"):
        env.reset(options={"scene": random_scene(30, 1)})
    with pytest.raises(ValueError, match="both name the episode's scene"):
        SweeperEnv(task="scenes").reset(options={"scene": other, "scene_seed": 4})
    with pytest.raises(ValueError, match="share one world"):
        SweeperVectorEnv(2, task="random").reset(options={"scene": other})


def test_queries_may_name_a_scene_file(tmp_path):
    from agents.evaluate import main

    other = SCENE_DISTRIBUTIONS["random"].draw(1_000_060)
    save_scene(other, tmp_path / "other.json")
    env = SweeperEnv(task="random", scene=other)
    points, heading, _ = env.draw_episode(seed=0)
    queries = tmp_path / "q.json"
    queries.write_text(json.dumps([{"scene": "other.json", "start": list(points[0]), "heading": heading,
                                    "goal": list(points[1])}]))
    out = tmp_path / "summary.json"
    assert main(["--agent", "tracker", "--queries", str(queries), "--json", str(out)]) == 0
    summary = json.loads(out.read_text())
    assert summary["task"] == "random" and summary["success_rate"] == 1.0
    queries.write_text(json.dumps([{"scene": "missing.json", "start": [1, 1], "goal": [50, 50]}]))
    from agents.suites import load

    with pytest.raises(ValueError, match="entry 0: scene file .*missing.json does not exist"):
        load(queries)


def test_the_scenes_benchmark_runs_and_prints_every_row(tmp_path):
    """A smoke run (figures are the benchmark's business, not a test's): every row is there."""
    root = __import__("pathlib").Path(__file__).resolve().parents[1]
    out = subprocess.run([sys.executable, str(root / "benchmarks" / "scenes.py"), "--resets", "2", "--steps", "60", "--good", "1",
                          "--json", str(tmp_path / "b.json")], capture_output=True, text=True, check=True).stdout
    for row in ("fixed scene (SweeperRandom-v0)", "SweeperScenes-v0: new scene", "SweeperScenesDense-v0: same scene again",
                "of which (medians)", "tracker replayed, new scenes", "(1 of 1 judged)"):
        assert row.strip() in out
    figures = json.loads((tmp_path / "b.json").read_text())
    assert figures["sweeper_env/SweeperScenes-v0"]["new_scene"]["n"] == 2
