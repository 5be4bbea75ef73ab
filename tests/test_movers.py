"""Moving obstacles: the certified distance, the collision rule at every instant, the lidar, the baseline
planner and its plans, determinism, the vector env and bad specs.

Distances are checked against dense sampling (every 1e-4 s, or finer) and shapely, not against the code
under test.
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
from sweeper_env.env.moving import MoverState, robot_motion
from sweeper_env.env.vector import SweeperVectorEnv
from sweeper_env.planner.moving import PathTable, baseline, static_routes
from sweeper_env.scene import SceneError, default_scene, load_scene, save_scene
from sweeper_env.scene.movers import RANDOM_MOVERS, Mover, check_movers, min_distance, mover_from_dict
from sweeper_env.env import optimum

from independent import min_distance as static_distance

SUITE = json.loads(open(__import__("pathlib").Path(__file__).parents[1] / "agents/suites/moving-200.json").read())


def shapely_shape(m: Mover, t: float):
    """The mover's shape at time t as a shapely geometry, from its raw spec (a disc buffered finely)."""
    c = m.position(t)
    if m.shape == "disc":
        return shapely.Point(c).buffer(m.radius, 512)
    return shapely.Polygon(np.asarray(m.vertices) + c)


def dense_distance(m: Mover, point_at, t0: float, t1: float, step: float = 1e-4) -> float:
    """The smallest distance over [t0, t1] on samples every ``step`` seconds, by direct geometry: a disc's
    centre distance less its radius, a polygon's distance from shapely."""
    ts = np.arange(t0, t1 + step / 2, step)
    p = point_at(ts)
    c = m.position(ts)
    if m.shape == "disc":
        return float((np.hypot(*(p - c).T) - m.radius).min())
    poly = shapely.Polygon(np.asarray(m.vertices))
    return float(shapely.distance(poly, shapely.points(p - c)).min())


def test_certified_distance_matches_dense_sampling_on_random_pieces_and_movers():
    rng = np.random.default_rng(5)
    scene = default_scene()
    movers = RANDOM_MOVERS.draw(rng, 12, scene, [np.array([0.0, 0.0])])
    assert {m.shape for m in movers} == {"disc", "polygon"} and {m.path for m in movers} == {"segment", "circle", "polyline"}
    for trial in range(60):
        m = movers[trial % len(movers)]
        t0 = float(rng.uniform(0, 200))
        x, y = m.position(t0 + 0.25) + rng.normal(0, 12, 2)
        v = float(rng.uniform(0, 5))
        k = float(rng.uniform(-0.1, 0.1)) if trial % 3 else 0.0
        point_at, accel = robot_motion(float(x), float(y), float(rng.uniform(-3, 3)), v, k, t0)
        d, lower = min_distance(m, point_at, t0, t0 + 0.5, v, accel)
        dense = dense_distance(m, point_at, t0, t0 + 0.5)
        assert d - lower <= 1e-6 + 1e-12  # the certified pair: within 1e-6
        if m.shape == "polygon" and d < 0:  # inside: shapely says 0, the env's distance is signed (negative)
            d = 0.0
        # it brackets the true minimum (dense sampling can only overestimate that)
        assert lower <= dense + 1e-9
        # within 1e-6 of the samples' minimum, which misses the true one by at most what the two close in 5e-5 s
        assert d <= dense + 1e-6 and dense - d <= (v + m.speed) * 5e-5 + 1e-6


def crossing_env(**kwargs):
    """A robot driving straight east across free space at (20, 400) -> ..., and a small fast disc that
    crosses its line between two step ends (far from it at both)."""
    mover = {"name": "crosser", "shape": "disc", "radius": 3.0, "path": "segment",
             "points": [[16.25, 275.0], [16.25, 475.0]], "speed": 100.0, "phase": 0.0}
    # at speed 100 the disc covers 50 units a period: y = 375 at t = 1, 400 at t = 1.25 (where the robot is then,
    # at x = 16.25), 425 at t = 1.5
    env = SweeperEnv(task="random", movers=[mover], **kwargs)
    return env, mover


def test_a_mover_crossing_between_step_ends_is_a_collision():
    env, spec = crossing_env()
    mover = mover_from_dict(spec)
    # the robot passes (16.25, 400) during step 3 (t in [1.0, 1.5]), as the disc does
    env.reset(seed=0, options={"start": [10.0, 400.0], "goal": [100.0, 400.0], "heading": 0.0})
    robot_x = lambda t: 10.0 + 5.0 * t  # noqa: E731
    ends = [0.5, 1.0, 1.5, 2.0]
    # at every step end the disc is more than 10 + 3 away from the robot: a check at step ends alone passes
    for t in ends:
        gap = math.hypot(robot_x(t) - mover.position(t)[0], 400.0 - mover.position(t)[1]) - 3.0
        assert gap > 10.0
    # yet between two of them it comes within 10 (dense sampling)
    point_at, _ = robot_motion(10.0, 400.0, 0.0, 5.0, 0.0, 0.0)
    assert dense_distance(mover, point_at, 0.0, 2.0, 1e-5) < 10.0
    causes = []
    for _ in range(4):
        _, _, terminated, _, info = env.step(np.array([1.0, 0.0]))
        causes.append(str(info["cause"]))
        if terminated:
            break
    assert causes[-1] == "collision" and info["min_clearance"] < 10.0
    # the step it happened in is the one the sampling finds
    first = next(t for t in np.arange(0, 2, 1e-4) if dense_distance(mover, point_at, t, t, 1.0) < 10.0)
    assert len(causes) == int(first // 0.5) + 1


def test_a_mover_that_runs_into_a_standing_robot_is_a_collision():
    spec = {"name": "ram", "shape": "polygon", "vertices": [[-6, -6], [6, -6], [6, 6], [-6, 6]], "path": "segment",
            "points": [[30.0, 430.0], [120.0, 430.0]], "speed": 2.0}
    for start, hits in (([80.0, 400.0], False), ([80.0, 430.0], True)):
        env = SweeperEnv(task="random", movers=[spec])
        env.reset(seed=0, options={"start": start, "goal": [250.0, 440.0], "heading": 0.0})
        ended = None
        for k in range(60):  # standing still (speed action -1) for 30 s: the square sweeps x in [30, 120] twice
            _, _, terminated, _, info = env.step(np.array([-1.0, 0.0]))
            assert info["speed"] == 0.0
            if terminated:
                ended = k
                break
        # 30 below the square's path (its edge 24 away): never hit; on it: hit while standing
        assert (ended is not None) == hits
        if hits:
            assert str(info["cause"]) == "collision" and info["min_clearance"] < 10.0


def test_the_lidar_sees_movers_as_pymunk_does():
    env = gym.make("sweeper_env/SweeperMoving-v0", n_movers=6)
    rng = np.random.default_rng(3)
    checked = 0
    for seed in range(6):
        env.reset(seed=seed)
        base = env.unwrapped
        for _ in range(20):
            env.step(rng.uniform(-1, 1, 2) * np.array([0.3, 1.0]) + np.array([-0.5, 0.0]))
            x, y, h = base.pose
            state = MoverState(base.episode.movers)
            state.sync(base.state.time)
            angles, max_range = base.lidar_geometry
            angles = h + angles
            static = base.world.lidar_pymunk(x, y, h, base.n_rays, max_range, base.lidar_fov)
            expect = np.minimum(static, state.ranges_pymunk(x, y, angles, max_range))
            assert np.allclose(base.lidar_ranges(), expect, atol=1e-6)
            obs = base.observation.observe(base.core)[0]
            assert np.allclose(obs[base.observation.index("lidar")], expect / max_range, atol=1e-5)
            checked += int((state.ranges_pymunk(x, y, angles, max_range) < static).any())
            if base._done:
                break
    assert checked > 0  # some rays did see a mover before a wall or an obstacle


def test_the_movers_part_and_the_lidar_rate():
    env = SweeperEnv(task="moving", observe_movers=2, lidar_rate=True, n_movers=3)
    obs, _ = env.reset(seed=1)
    assert env.observation_space.shape == (44 + 12 + 32,)  # the default parts, 2 movers, a rate per ray
    assert np.all(obs[env.observation.index("lidar_rate")] == 0)
    obs2, *_ = env.step(np.array([0.5, 0.0]))
    part = obs2[env.observation.index("movers")].reshape(2, 6)
    x, y, h = env.pose
    t = env.state.time
    centres = np.array([m.position(t) for m in env.episode.movers])
    near = np.argsort(np.hypot(*(centres - [x, y]).T))[:2]
    for row, j in zip(part, near):
        dx, dy = centres[j] - [x, y]
        vx, vy = env.episode.movers[j].velocity(t)
        forward, left = math.cos(h) * dx + math.sin(h) * dy, -math.sin(h) * dx + math.cos(h) * dy
        want = [1.0, forward / 200, left / 200, (math.cos(h) * vx + math.sin(h) * vy) / 5,
                (-math.sin(h) * vx + math.cos(h) * vy) / 5, env.episode.movers[j].radius / 200]
        assert np.allclose(row, np.clip(want, -1, 1), atol=1e-5)
    rate = obs2[env.observation.index("lidar_rate")]
    assert np.allclose(rate, np.clip(obs2[env.observation.index("lidar")] - obs[env.observation.index("lidar")], -1, 1), atol=1e-5)


def test_random_movers_keep_off_the_start_and_goal_and_are_seeded():
    env = gym.make("sweeper_env/SweeperMoving-v0")
    for seed in range(20):
        env.reset(seed=seed)
        ep = env.unwrapped.episode
        assert len(ep.movers) == 3
        for m in ep.movers:
            track = m.position(np.linspace(0, m.cycle / max(m.speed, 1e-9), 2000))
            shape = shapely.Polygon(m.outline(0.0, 256) - m.position(0.0))  # the raw outline, about its reference
            for p in (ep.start, ep.goal):
                # the shape's nearest approach over its trajectory (a disc's 256-gon lies inside it: 0.02 slack)
                d = float(shapely.distance(shape, shapely.points(p - track)).min())
                assert d >= 10.0 - (0.02 if m.shape == "disc" else 1e-6)
            lo, hi = m.trajectory_box()
            assert (lo >= 0).all() and (hi <= 800).all()
    a, b = gym.make("sweeper_env/SweeperMoving-v0"), gym.make("sweeper_env/SweeperMoving-v0")
    a.reset(seed=11)
    b.reset(seed=11)
    assert [m.to_dict() for m in a.unwrapped.episode.movers] == [m.to_dict() for m in b.unwrapped.episode.movers]


def _episode_digest(seed: int) -> list:
    env = gym.make("sweeper_env/SweeperMoving-v0", mover_baseline=False)
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    out = [obs.tolist()]
    for _ in range(30):
        obs, r, te, tr, info = env.step(rng.uniform(-1, 1, 2))
        out.append([obs.tolist(), r, info["clearance"]])
        if te or tr:
            break
    return out


def test_same_seed_same_episode_across_processes():
    here = _episode_digest(4)
    code = ("import json, sys; sys.path.insert(0, 'tests'); from test_movers import _episode_digest; "
            "print(json.dumps(_episode_digest(4)))")
    other = json.loads(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                                      cwd=__import__("pathlib").Path(__file__).parents[1]).stdout)
    assert json.loads(json.dumps(here)) == other


def test_the_vector_env_equals_single_envs_with_movers():
    n = 3
    vec = SweeperVectorEnv(num_envs=n, task="moving", speed_limiter=True, route_hint=True, mover_baseline=False,
                           observe_movers=2)
    singles = [SweeperEnv(task="moving", speed_limiter=True, route_hint=True, mover_baseline=False, observe_movers=2)
               for _ in range(n)]
    obs, _ = vec.reset(seed=20)
    for i, env in enumerate(singles):
        o, _ = env.reset(seed=20 + i)
        assert np.allclose(obs[i], o)
    rng = np.random.default_rng(0)
    done = [False] * n
    for _ in range(40):
        actions = rng.uniform(-1, 1, (n, 2)).astype(np.float32)
        obs, rew, term, trunc, info = vec.step(actions)
        for i, env in enumerate(singles):
            if done[i]:
                continue
            o, r, te, tr, inf = env.step(actions[i])
            assert np.allclose(obs[i], o, atol=1e-6) and abs(rew[i] - r) < 1e-9 and te == term[i] and tr == trunc[i]
            assert abs(info["clearance"][i] - inf["clearance"]) < 1e-9
            done[i] = te or tr
        if all(done):
            break


def test_bad_mover_specs_are_refused_naming_the_mover():
    good = {"name": "m", "shape": "disc", "radius": 5, "path": "segment", "points": [[100, 100], [200, 100]]}
    cases = [
        ({**good, "name": "neg", "radius": -3}, r"mover 'neg'.*'radius' must be > 0"),
        ({**good, "name": "out", "points": [[100, 100], [900, 100]]}, r"mover #1 \('out'\): its trajectory leaves the square"),
        ({**good, "name": "nan", "speed": float("nan")}, r"mover 'nan'.*'speed' must be a finite number"),
        ({**good, "name": "edge", "points": [[2, 100], [200, 100]]}, r"'edge'.*leaves the square"),
        ({**good, "name": "poly", "shape": "polygon", "vertices": [[0, 0], [1, 1], [2, 2]]}, r"'poly'.*convex"),
        ({**good, "colour": "red"}, r"unknown keys \['colour'\]"),
        ({**good, "name": "ph", "phase": 1.5}, r"'ph'.*'phase'"),
    ]
    for spec, message in cases:
        with pytest.raises(ValueError, match=message):
            SweeperEnv(task="random", movers=[good, spec] if spec.get("name") != "m" else [spec])
    with pytest.raises(ValueError, match="movers must be None, 'random'"):
        SweeperEnv(movers="lots")
    with pytest.raises(ValueError, match="observe moving obstacles"):
        SweeperEnv(task="random", observe_movers=2)
    with pytest.raises(ValueError, match="reset option 'movers' needs an env built with movers"):
        SweeperEnv(task="random").reset(seed=0, options={"movers": [good]})


def test_scene_files_declare_movers_in_version_2(tmp_path):
    scene = default_scene()
    movers = check_movers([{"name": "a", "shape": "disc", "radius": 8, "path": "circle", "center": [650, 350],
                            "path_radius": 40, "speed": 2.0, "phase": 0.3}], scene.bounds)
    with_movers = type(scene)(obstacles=scene.obstacles, points=scene.points, name="cumcm-moving", movers=movers)
    path = save_scene(with_movers, tmp_path / "moving.json")
    data = json.loads(path.read_text())
    assert data["version"] == 2 and data["movers"][0]["path"] == "circle"
    back = load_scene(path)
    assert back == with_movers and back.movers[0].to_dict() == movers[0].to_dict()
    env = SweeperEnv(task="random", scene=str(path))
    env.reset(seed=0)
    assert [m.name for m in env.episode.movers] == ["a"]
    data["version"] = 1
    path.write_text(json.dumps(data))
    with pytest.raises(SceneError, match="'movers' needs scene version 2"):
        load_scene(path)
    # a version 1 file still reads, without movers
    assert json.loads((__import__("pathlib").Path(sweeper_env.__file__).parent / "scene/data/cumcm2012.json").read_text())["version"] == 1


def independent_plan_distances(plan, movers, scene, step: float = 1e-3):
    """A baseline plan sampled every ``step`` seconds, from its raw speeds: the smallest distance to any
    mover (shapely) and to any static obstacle (shapely), measured without the planner's code."""
    table = PathTable(plan.path, scene.max_speed)
    ts = np.append(np.arange(plan.t0, plan.arrival, step), plan.arrival)
    k = np.minimum(((ts - plan.t0) // plan.dt).astype(int), len(plan.speeds) - 1)
    v = np.array(plan.speeds)
    starts = np.concatenate([[0.0], np.cumsum(v * plan.dt)])
    s = starts[k] + v[k] * (ts - plan.t0 - k * plan.dt)
    pts = table.points(s)
    to_movers = math.inf
    for m in movers:
        c = m.position(ts)
        if m.shape == "disc":
            to_movers = min(to_movers, float((np.hypot(*(pts - c).T) - m.radius).min()))
        else:
            to_movers = min(to_movers, float(shapely.distance(shapely.Polygon(m.vertices), shapely.points(pts - c)).min()))
    return to_movers, static_distance(scene, pts), s


@pytest.mark.parametrize("index", [0, 3, 9, 17])
def test_baseline_plans_are_legal_and_never_beat_the_static_lower_bound(index):
    scene = default_scene()
    q = SUITE[index]
    movers = check_movers(q["movers"], scene.bounds)
    points = [np.array(q["start"]), np.array(q["goal"])]
    plan = baseline(scene, points, q["heading"], movers, 0.5)
    static = optimum.fastest(scene, points, q["heading"])["time"]
    assert plan is not None
    assert plan.time >= static - 1e-9  # the static optimum is a lower bound
    to_movers, to_obstacles, s = independent_plan_distances(plan, movers, scene)
    assert to_movers >= 10.0 - 1e-6 and to_obstacles >= 10.0 - 1e-6
    # piecewise-constant speeds within the path's rollover limits, reaching its end at the arrival
    table = PathTable(plan.path, 5.0)
    for k, v in enumerate(plan.speeds):
        s0 = sum(plan.speeds[:k]) * 0.5
        assert 0 <= v <= table.limit_over(s0, min(table.length, s0 + v * 0.5)) + 1e-9
    assert abs(s[-1] - plan.path.length) < 1e-6


def test_a_blocking_mover_makes_the_baseline_wait_and_stay_legal():
    scene = default_scene()
    start, goal = np.array([20.0, 400.0]), np.array([110.0, 400.0])
    route = static_routes(scene, [start, goal], 0.0, 1)[0]
    assert len(route.pieces) == 1  # straight east along y = 400
    # a disc that patrols across it at x = 65, slowly, and blocks it (within 20 of y = 400) for the first 22 s
    mover = mover_from_dict({"name": "gate", "shape": "disc", "radius": 10.0, "path": "segment",
                             "points": [[65.0, 355.0], [65.0, 445.0]], "speed": 1.5, "phase": 0.175})
    plan = baseline(scene, [start, goal], 0.0, (mover,), 0.5, routes=[route])
    assert plan is not None and plan.time > route.duration(5.0) + 10.0  # it had to give way
    assert 0.0 in plan.speeds
    to_movers, to_obstacles, _ = independent_plan_distances(plan, (mover,), scene)
    assert to_movers >= 10.0 - 1e-6 and to_obstacles >= 10.0 - 1e-6


def test_info_has_the_mover_yardsticks_and_the_tracker_drives_the_baseline():
    from agents.registry import make_agent
    from agents.rollout import rollout

    env = gym.make("sweeper_env/SweeperMoving-v0")
    _, info = env.reset(seed=0)
    for key in ("static_optimal_time", "time_ratio_static", "baseline_time", "time_ratio_baseline"):
        assert info[key] == -1.0
    agent = make_agent("tracker")
    for k in (0, 5):
        q = SUITE[k]
        options = {"start": np.array(q["start"]), "goal": np.array(q["goal"]), "heading": q["heading"], "movers": q["movers"]}
        end, _ = rollout(env, agent, seed=0, options=options)
        assert end["is_success"], end["cause"]
        assert end["static_optimal_time"] <= end["baseline_time"] + 1e-9
        assert math.isclose(end["time_ratio_baseline"], end["path_time"] / end["baseline_time"])
        assert end["min_clearance"] >= 10.0
