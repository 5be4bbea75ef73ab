"""SweeperEnv: Gymnasium and SB3 checks, determinism, the rules at their edges, rewards and plumbing."""

import json
import math
import pickle
import subprocess
import sys

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import sweeper_env  # noqa: F401
from sweeper_env.env import SweeperEnv
from sweeper_env.robot import integrate, speed_limit
from sweeper_env.scene import SceneError, scene_from_dict

# Headings given explicitly keep the slow fastest-path optimisation (used for the default) out of most tests.
FAST = dict(optimal_time="shortest", start_heading=1.2)


@pytest.mark.parametrize("task", ["O-A", "O-B", "O-C", "O-A-B-C-O", "random"])
@pytest.mark.parametrize("obs_mode", ["flat", "dict"])
def test_gymnasium_and_sb3_checkers(task, obs_mode):
    from stable_baselines3.common.env_checker import check_env as sb3_check

    kwargs = dict(FAST, task=task, obs_mode=obs_mode)
    if task == "random":
        kwargs["start_heading"] = "random"
    env = SweeperEnv(**kwargs)
    check_env(env, skip_render_check=True)
    sb3_check(SweeperEnv(**kwargs), warn=True)


@pytest.mark.parametrize("mode", ["rgb_array", "human"])
def test_render_modes(mode):
    env = SweeperEnv(render_mode=mode, **FAST)
    check_env(env)  # includes the render check
    env.reset(seed=0)
    frame = env.render()
    if mode == "rgb_array":
        assert frame.shape == (600, 600, 3) and frame.dtype == np.uint8
        assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 4  # scene, margins, robot, path drawn
    else:
        assert frame is None
    env.close()


def test_default_start_heading_is_the_fastest_paths():
    from sweeper_env.planner import Planner

    env = SweeperEnv()
    _, info = env.reset(seed=0)
    planner = Planner()
    fast = planner.fastest(planner.scene.point("O"), planner.scene.point("A"))
    assert abs(math.remainder(info["start_heading"] - fast.start_heading, 2 * math.pi)) < 1e-9


def rollout(env, seed, n=60):
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    out = [obs]
    for _ in range(n):
        a = rng.uniform(-1, 1, 2) * np.array([0.4, 1.0]) - np.array([0.5, 0.0])
        obs, r, term, trunc, _ = env.step(a)
        out.append(np.append(obs, r))
        if term or trunc:
            obs, _ = env.reset()
            out.append(obs)
    return np.concatenate(out)


def test_same_seed_same_episode_also_in_another_process():
    kwargs = dict(task="random", start_heading="random", optimal_time="shortest")
    a = rollout(SweeperEnv(**kwargs), 7)
    b = rollout(SweeperEnv(**kwargs), 7)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, rollout(SweeperEnv(**kwargs), 8))
    code = (
        "import json, sys; sys.path.insert(0, 'tests'); from test_env import rollout; from sweeper_env.env import SweeperEnv;"
        f"print(json.dumps(rollout(SweeperEnv(**{kwargs!r}), 7).tolist()))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=True)
    assert np.array_equal(np.array(json.loads(out.stdout)), a)


def drive(env, action, start, heading, steps=1):
    env.reset(options={"start": start, "heading": heading})
    for _ in range(steps):
        obs, r, term, trunc, info = env.step(action)
        if term or trunc:
            break
    return r, term, info


def test_cutting_a_corner_is_caught():
    # (65, 200) and (90, 225) both keep 15 from square 5; the line between passes 3.5 from its corner (80, 210)
    length = math.hypot(25, 25)
    env = SweeperEnv(control_period=length / 5.0, **FAST)
    _, term, info = drive(env, np.array([1.0, 0.0]), (65, 200), math.radians(45))
    assert term and info["cause"] == "collision"
    # the same length beside the corner, kept 10.5 away, is legal
    _, term, info = drive(env, np.array([1.0, 0.0]), (65, 180), math.radians(90))
    assert not term and info["clearance"] >= 10


def test_crossing_a_narrow_gap_is_caught():
    scene = scene_from_dict({"bounds": [0, 0, 200, 200], "obstacles": [
        {"type": "polygon", "vertices": [[60, 90], [92, 90], [92, 110], [60, 110]]},
        {"type": "polygon", "vertices": [[111, 90], [140, 90], [140, 110], [111, 110]]}],
        "points": {"O": [101.5, 40], "A": [101.5, 170]}})
    env = SweeperEnv(scene=scene, control_period=120 / 5, **FAST)  # one step from y=40 to y=160 across the gap
    _, term, info = drive(env, np.array([1.0, 0.0]), (101.5, 40), math.radians(90))
    assert term and info["cause"] == "collision"
    assert 9.4 < info["min_clearance"] < 9.6  # the gap is 19 wide: 9.5 from each side


def test_rollover_at_and_just_above_the_limit():
    env = SweeperEnv(**FAST)
    limit = speed_limit(10.0)
    at = np.array([2 * limit / 5 - 1, 1.0])  # speed exactly v(10) = 2.5 on radius 10
    _, term, info = drive(env, at, (40, 20), 0.0)
    assert not term and info["speed"] <= info["speed_limit"] * (1 + 1e-9)
    above = np.array([2 * limit / 5 - 1 + 1e-6, 1.0])
    _, term, info = drive(env, above, (40, 20), 0.0)
    assert term and info["cause"] == "rollover"
    limited = SweeperEnv(speed_limiter=True, **FAST)
    _, term, info = drive(limited, np.array([1.0, 1.0]), (40, 20), 0.0)
    assert not term and info["speed_limited"] and info["speed"] == pytest.approx(limit)


def test_leaving_the_square_ends_the_episode():
    env = SweeperEnv(**FAST)
    _, term, info = drive(env, np.array([1.0, 0.0]), (20, 40), math.pi, steps=20)
    assert term and info["cause"] == "out_of_bounds"


def test_goal_time_is_the_exact_moment_of_arrival():
    env = SweeperEnv(**FAST)
    start, goal = np.array([100.0, 260.0]), np.array([190.0, 260.0])  # a free straight line below triangle 6
    env.reset(options={"start": start, "heading": 0.0, "goal": goal})
    for _ in range(100):
        _, _, term, trunc, info = env.step(np.array([1.0, 0.0]))
        if term or trunc:
            break
    assert info["cause"] == "goal" and info["is_success"]
    assert info["elapsed_time"] == pytest.approx((90 - env.goal_tolerance) / 5.0, abs=1e-9)
    assert info["path_length"] == pytest.approx(90 - env.goal_tolerance, abs=1e-9)


def episode_return(env, policy, options, steps=2000):
    env.reset(options=options)
    total = 0.0
    for _ in range(steps):
        _, r, term, trunc, info = env.step(policy(env))
        assert abs(sum(v for k, v in info.items() if k.startswith("reward_")) - r) < 1e-12
        total += r
        if term or trunc:
            return total, info
    raise AssertionError("episode did not end")


def test_every_success_returns_more_than_every_failure():
    env = SweeperEnv(**FAST)
    opts = {"start": (100.0, 260.0), "heading": 0.0, "goal": (190.0, 260.0)}
    successes, failures = [], []
    for speed in (1.0, 0.0, -0.3):  # fast, half speed, slow: all straight into the goal
        ret, info = episode_return(env, lambda e, s=speed: np.array([s, 0.0]), opts)
        assert info["is_success"]
        successes.append(ret)
    for policy, cause in (
        (lambda e: np.array([1.0, 0.3]), "collision"),           # curves up into triangle 6
        (lambda e: np.array([1.0, 1.0]), "rollover"),            # full speed on the tightest turn
        (lambda e: np.array([-1.0, 0.0]), "time_limit"),         # stands still
    ):
        ret, info = episode_return(env, policy, opts)
        assert info["cause"] == cause
        failures.append(ret)
    assert min(successes) > max(failures)


def test_integrator_ends_where_the_planners_pieces_end():
    from sweeper_env.planner import Planner

    planner = Planner()
    s = planner.scene
    paths = [planner.shortest(s.point("O"), s.point("B")), planner.fastest(s.point("O"), s.point("A"), arcs_per_turn=1)]
    for path in paths:
        for piece in path.pieces:
            h = piece.start_heading()
            k = piece.direction / piece.radius if hasattr(piece, "radius") else 0.0
            v = speed_limit(piece.radius) if hasattr(piece, "radius") else 5.0
            x, y, hh = integrate(piece.start[0], piece.start[1], h, v, k, piece.length / v)
            assert abs(x - piece.end[0]) < 1e-9 and abs(y - piece.end[1]) < 1e-9
            assert abs(math.remainder(hh - piece.end_heading(), 2 * math.pi)) < 1e-9


def test_bad_input_is_named():
    env = SweeperEnv(**FAST)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan, 0.0]))
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([0.0, np.inf]))
    with pytest.raises(ValueError, match="unknown task"):
        SweeperEnv(task="O-D")
    with pytest.raises(ValueError, match="obs_mode"):
        SweeperEnv(obs_mode="pixels")
    with pytest.raises(ValueError, match="control_period"):
        SweeperEnv(control_period=-1)
    with pytest.raises(SceneError, match="start .* obstacle 5"):
        env.reset(options={"start": (150, 150)})
    with pytest.raises(SceneError, match="outside the bounds"):
        env.reset(options={"goal": (900, 10)})
    with pytest.raises(ValueError, match="unknown reset options"):
        env.reset(options={"speed": 3})
    with pytest.raises(SceneError, match="not valid JSON"):
        SweeperEnv(scene=__file__)


def test_out_of_range_actions_are_clipped():
    a, b = SweeperEnv(**FAST), SweeperEnv(**FAST)
    oa, _ = a.reset(seed=0)
    ob, _ = b.reset(seed=0)
    ra = a.step(np.array([3.0, -7.0]))
    rb = b.step(np.array([1.0, -1.0]))
    assert np.array_equal(ra[0], rb[0]) and ra[1] == rb[1]


def test_near_penalty_charges_the_band_beyond_the_clearance():
    from shapely.geometry import LineString, Point

    # a straight run past a disc: the closest approach is 10.4 from it, inside a 1.0 band beyond the clearance
    scene = scene_from_dict({"bounds": [0, 0, 200, 120], "obstacles": [
        {"type": "circle", "center": [100, 60], "radius": 40}], "points": {"O": [20, 9.6], "A": [180, 9.6]}})
    kwargs = dict(scene=scene, optimal_time="shortest", start_heading=0.0, near_penalty=2.0, near_margin=1.0)
    env, plain = SweeperEnv(**kwargs), SweeperEnv(**{**kwargs, "near_penalty": 0.0})
    env.reset(options={"start": (20, 9.6), "heading": 0.0, "goal": (180, 9.6)})
    plain.reset(options={"start": (20, 9.6), "heading": 0.0, "goal": (180, 9.6)})
    charged = []
    for _ in range(50):  # 2.5 a step, from x = 20 to 145
        x0 = env.state.x
        _, r, term, _, info = env.step(np.array([1.0, 0.0]))
        _, r0, *_ = plain.step(np.array([1.0, 0.0]))
        # the swept clearance of the step, from shapely: distance from the disc's centre to the segment, less 40
        c = LineString([(x0, 9.6), (env.state.x, 9.6)]).distance(Point(100, 60)) - 40
        expected = -2.0 * env.dt * min(max(1 - (c - 10) / 1.0, 0), 1)
        assert info["reward_near"] == pytest.approx(expected, abs=1e-9)
        assert r - r0 == pytest.approx(expected, abs=1e-9)  # the only difference the option makes
        charged.append(expected < 0)
        assert not term
    assert any(charged) and not all(charged)  # charged near the disc only
    with pytest.raises(ValueError, match="near_margin"):
        SweeperEnv(near_margin=0.0)
    with pytest.raises(ValueError, match="near_penalty"):
        SweeperEnv(near_penalty=-1.0)


def _run_past_disc(**kwargs):
    """Drive straight past a disc whose closest approach is 10.4 (the scene of the test above): each step's
    swept clearance from shapely, and what the env said of it."""
    from shapely.geometry import LineString, Point

    scene = scene_from_dict({"bounds": [0, 0, 200, 120], "obstacles": [
        {"type": "circle", "center": [100, 60], "radius": 40}], "points": {"O": [20, 9.6], "A": [180, 9.6]}})
    env = SweeperEnv(scene=scene, optimal_time="shortest", start_heading=0.0, **kwargs)
    env.reset(options={"start": (20, 9.6), "heading": 0.0, "goal": (180, 9.6)})
    steps = []
    for _ in range(50):
        x0 = env.state.x
        _, r, term, _, info = env.step(np.array([1.0, 0.0]))
        c = LineString([(x0, 9.6), (env.state.x, 9.6)]).distance(Point(100, 60)) - 40
        steps.append((c, info, term))
        if term:
            break
    return steps


@pytest.mark.parametrize("margin", [0.0, 0.3, 0.5, 2.0])
def test_safety_margin_is_a_stricter_collision_rule(margin):
    steps = _run_past_disc(safety_margin=margin)
    first_close = next((k for k, (c, _, _) in enumerate(steps) if c < 10 + margin - 1e-9), None)
    if margin < 0.4:  # the run never comes within 10 + margin: no collision, 50 steps driven
        assert first_close is None and len(steps) == 50 and not any(t for *_, t in steps)
    else:  # ended by a collision at the first step shapely puts inside the margin, not before
        assert first_close is not None and len(steps) == first_close + 1
        c, info, term = steps[-1]
        assert term and info["cause"] == "collision" and info["cost"] == 1.0
        assert info["min_clearance"] == pytest.approx(c, abs=1e-9)  # the true distance is reported, >= 10


def test_near_band_wider_than_one_unit_and_beyond_a_safety_margin():
    # a 3-unit band beyond a 0.2 margin (limit 10.2): the closest approach 10.4 is 0.2 into it, and steps up
    # to 13.2 away are charged (beyond the 1 unit the world used to measure motions to)
    steps = _run_past_disc(near_penalty=2.0, near_margin=3.0, safety_margin=0.2)
    assert len(steps) == 50
    far_charged = 0
    for c, info, _ in steps:
        expected = -2.0 * 0.5 * min(max(1 - (c - 10.2) / 3.0, 0), 1)
        assert info["reward_near"] == pytest.approx(expected, abs=1e-9)
        far_charged += 11.2 < c < 13.2
    assert far_charged > 0


def test_safety_margin_keeps_random_starts_and_headings_away():
    from tests.independent import min_distance

    env = SweeperEnv(task="random", optimal_time="shortest", safety_margin=3.0)
    for seed in range(40):
        _, info = env.reset(seed=seed)
        start, h = np.array(info["start"]), info["start_heading"]
        ahead = start + np.linspace(0, 10, 41)[:, None] * np.array([math.cos(h), math.sin(h)])
        assert min_distance(env.scene, ahead) >= 13.0 - 1e-9
    with pytest.raises(ValueError, match="safety_margin"):
        SweeperEnv(safety_margin=-0.5)


def test_cost_mode_keeps_the_episode_running():
    env = SweeperEnv(terminate_on_violation=False, **FAST)
    env.reset(options={"start": (100.0, 260.0), "heading": 0.0})
    costs, terminated = [], False
    for _ in range(40):
        _, _, term, trunc, info = env.step(np.array([1.0, 0.3]))
        costs.append(info["cost"])
        terminated |= term
    assert sum(costs) > 0 and not terminated
    assert info["reward_penalty"] == 0.0


def test_time_limit_truncates():
    env = SweeperEnv(**FAST)
    env.reset(seed=0)
    for _ in range(10_000):
        _, _, term, trunc, info = env.step(np.array([-1.0, 0.0]))
        if term or trunc:
            break
    assert trunc and not term and info["cause"] == "time_limit"
    assert info["elapsed_time"] == pytest.approx(env.episode.time_limit, abs=env.dt)


def test_pickle_round_trip_steps_identically():
    env = SweeperEnv(**FAST)
    env.reset(seed=3)
    env.step(np.array([0.5, 0.2]))
    copy = pickle.loads(pickle.dumps(env))
    a = env.step(np.array([0.1, -0.4]))
    b = copy.step(np.array([0.1, -0.4]))
    assert np.array_equal(a[0], b[0]) and a[1] == b[1]


def test_lidar_matches_pymunk_ray_casts():
    env = SweeperEnv(**FAST)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    checked = 0
    for _ in range(300):
        x, y, h = rng.uniform(0, 800), rng.uniform(0, 800), rng.uniform(-math.pi, math.pi)
        if env.world.clearance(x, y) < 10:
            continue
        fast = env.world.lidar(x, y, h, 32, 200.0, 2 * math.pi)
        ref = env.world.lidar_pymunk(x, y, h, 32, 200.0, 2 * math.pi)
        assert np.allclose(fast, ref, atol=1e-6)
        checked += 1
    assert checked > 100


def test_made_by_id_in_fresh_processes():
    code = (
        "import gymnasium as gym, numpy as np\n"
        "from stable_baselines3.common.vec_env import SubprocVecEnv\n"
        "kw = dict(optimal_time='shortest', start_heading=1.2)\n"
        "def make():\n"
        "    return gym.make('sweeper_env:sweeper_env/Sweeper-v0', **kw)\n"
        "if __name__ == '__main__':\n"
        "    v = gym.vector.AsyncVectorEnv([make, make], context='spawn')\n"
        "    o, _ = v.reset(seed=0); o2 = v.step(np.zeros((2, 2)))[0]; v.close()\n"
        "    s = SubprocVecEnv([make, make], start_method='spawn')\n"
        "    s.seed(0); s.reset(); s.step(np.zeros((2, 2))); s.close()\n"
        "    print('ok', o.shape, o2.shape)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "ok (2, 44) (2, 44)" in out.stdout


def test_record_video(tmp_path):
    from gymnasium.wrappers import RecordVideo

    env = RecordVideo(SweeperEnv(render_mode="rgb_array", **FAST), str(tmp_path), episode_trigger=lambda e: True,
                      disable_logger=True)
    env.reset(seed=0)
    for _ in range(20):
        env.step(np.array([0.0, 0.0]))
    env.close()
    videos = list(tmp_path.glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 1000


def test_start_heading_interval_draws_legal_headings_within_it():
    from tests.independent import min_distance

    env = SweeperEnv(task="random", optimal_time="shortest", start_heading=(2.5, 4.0))  # across +-pi
    again = SweeperEnv(task="random", optimal_time="shortest", start_heading=[2.5, 4.0])  # a list, as JSON has it
    seen = []
    for seed in range(30):
        _, info = env.reset(seed=seed)
        assert again.reset(seed=seed)[1]["start_heading"] == info["start_heading"]  # same seed, same draw
        h, start = info["start_heading"], np.array(info["start"])
        assert 2.5 - 1e-12 <= h % (2 * math.pi) <= 4.0 + 1e-12 and -math.pi <= h <= math.pi
        ahead = start + np.linspace(0, 10, 41)[:, None] * np.array([math.cos(h), math.sin(h)])
        assert min_distance(env.scene, ahead) >= 10.0 - 1e-9
        seen.append(h % (2 * math.pi))
    assert min(seen) < 2.8 and max(seen) > 3.7  # spread over the interval, not one end of it
    for bad in [(1.0,), (0.5, 0.1), ("a", 1.0), (0.0, 7.0), (0.0, math.nan)]:
        with pytest.raises(ValueError, match="start_heading"):
            SweeperEnv(start_heading=bad)
