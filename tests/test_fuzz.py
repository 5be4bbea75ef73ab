"""Fuzzing every public surface: random scenes, queries, env options, reset options, actions, cache bytes.

The contract each time: a clear exception of a documented type (SceneError, PlanningError or another
ValueError; TypeError for an argument of the wrong kind; RuntimeError for stepping an ended episode), or a
result that passes the checks of ``tests/independent.py``, which do not use the planner's geometry.
Examples are derandomised, so CI sees the same ones on every run.
"""

import json
import math
import warnings

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from independent import assert_legal, legal_time, min_distance
from sweeper_env.env import SweeperEnv, optimum
from sweeper_env.planner import Path, Planner, PlanningError
from sweeper_env.scene import SceneError, default_scene, scene_from_dict
from test_reliability import fresh_entry

FUZZ = settings(deadline=None, derandomize=True, database=None, max_examples=400,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
#: What a refusal may be; anything else (IndexError, KeyError, ZeroDivisionError, ...) is a crash.
REFUSALS = (ValueError, TypeError)
JUNK = [None, True, "10", float("nan"), float("inf"), -1e308, [], {}, [1.0, 2.0, 3.0]]

number = st.one_of(st.integers(-20, 220), st.floats(-20, 220, allow_nan=False))
junk = st.sampled_from(JUNK)


def mostly(good, bad=junk, one_in: int = 10):
    """``bad`` once in ``one_in`` draws, else ``good``: most examples get far enough for their results to be
    checked, and every option still meets its bad values."""
    # the bad draw is a middle value: Hypothesis favours the ends of a range
    return st.integers(0, one_in - 1).flatmap(lambda k: bad if k == one_in // 2 else good)


def refused(exc: Exception) -> None:
    assert isinstance(exc, REFUSALS), f"{type(exc).__name__} is not a documented refusal: {exc}"
    assert str(exc).strip(), "a refusal must say why"


@st.composite
def polygon_entry(draw):
    """A convex polygon entry, then perhaps one edit that keeps its shape or one that breaks it."""
    cx, cy = draw(st.floats(40, 160)), draw(st.floats(40, 160))
    r = draw(st.floats(2, 40))
    angles = sorted(set(draw(st.lists(st.floats(0, 2 * math.pi, exclude_max=True), min_size=3, max_size=7))))
    v = [[cx + r * math.cos(a), cy + r * math.sin(a)] for a in angles]
    if draw(st.booleans()):
        v = [[round(x), round(y)] for x, y in v]  # integer corners: collinear and repeated ones appear
    edit = draw(st.sampled_from(["none", "close", "repeat", "reverse", "midpoint", "spike", "shuffle", "junk"]))
    k = draw(st.integers(0, len(v) - 1))
    if edit == "close":
        v = v + [v[0]]
    elif edit == "repeat":
        v = v[:k + 1] + [list(v[k])] + v[k + 1:]
    elif edit == "reverse":
        v = v[::-1]
    elif edit == "midpoint":
        a, b = v[k], v[(k + 1) % len(v)]
        v = v[:k + 1] + [[(a[0] + b[0]) / 2, (a[1] + b[1]) / 2]] + v[k + 1:]
    elif edit == "spike":
        a, b = v[k], v[(k + 1) % len(v)]
        v = v[:k + 1] + [[2 * b[0] - a[0], 2 * b[1] - a[1]]] + v[k + 1:]
    elif edit == "shuffle":
        v = draw(st.permutations(v))
    elif edit == "junk":
        v[k] = [draw(junk), v[k][1]]
    return {"type": "polygon", "vertices": v}


def with_unknown_key(dicts):
    """Dictionaries of ``dicts``, one in ten with a key nobody knows."""
    return st.tuples(dicts, mostly(st.just({}), st.just({"colour": "red"}))).map(lambda t: {**t[0], **t[1]})


circle_entry = st.fixed_dictionaries({"type": st.just("circle"),
                                      "center": mostly(st.tuples(st.floats(40, 160), st.floats(40, 160)),
                                                       st.one_of(junk, st.tuples(number, number))),
                                      "radius": mostly(st.floats(0.5, 40))})
scene_data = with_unknown_key(st.fixed_dictionaries({
    "bounds": mostly(st.just([0, 0, 200, 200])),
    "clearance": mostly(st.sampled_from([10, 12.5]), st.one_of(junk, st.sampled_from([0, 2.5]))),
    "robot": mostly(st.sampled_from([{}, {"min_turn_radius": 10}]), st.just({"min_turn_raduis": 10})),
    "obstacles": st.sampled_from([2, 3, 1, 0]).flatmap(
        lambda n: st.lists(st.one_of(polygon_entry(), circle_entry), min_size=n, max_size=n)),
}, optional={"points": st.dictionaries(st.sampled_from("OAB"), mostly(st.tuples(number, number)), max_size=2),
             "version": mostly(st.sampled_from([1, 2]), st.sampled_from([3, "1"]))}))


def check_scene(data: dict, scene) -> None:
    """An accepted scene is the scene written: each polygon the same convex shape, everything in bounds."""
    scale = 200.0**2
    for raw, obstacle in zip(data["obstacles"], scene.obstacles):
        if raw["type"] == "polygon":
            # snapped to 1e-7, since the scene merges vertices closer than 1e-9 of the coordinates' scale
            written = shapely.set_precision(shapely.Polygon(raw["vertices"]), 1e-7)
            stored = shapely.Polygon(obstacle.vertices)
            assert written.is_valid and abs(written.area - written.convex_hull.area) <= 1e-9 * scale
            assert written.symmetric_difference(stored).area <= 1e-9 * scale, "the stored polygon is another shape"
        else:
            assert np.allclose(obstacle.center, raw["center"]) and obstacle.radius == raw["radius"]
    x0, y0, x1, y1 = scene.bounds
    for p in scene.points.values():
        assert x0 - 1e-9 <= p[0] <= x1 + 1e-9 and y0 - 1e-9 <= p[1] <= y1 + 1e-9  # the scene's tolerance
        assert min_distance(scene, np.array([p])) >= scene.clearance - 1e-9  # inf without obstacles


@FUZZ
@given(scene_data, st.lists(st.tuples(st.floats(0, 200), st.floats(0, 200)), min_size=2, max_size=2))
def test_random_scenes_are_refused_or_planned_around(data, query):
    try:
        scene = scene_from_dict(data)
        planner = Planner(scene)  # it refuses a clearance below the turning radius
    except Exception as exc:  # noqa: BLE001  (the type is what is checked)
        assert isinstance(exc, SceneError), f"{type(exc).__name__}: {exc}"
        event("scene refused")
        return
    check_scene(data, scene)
    event(f"scene accepted with {len(scene.obstacles)} obstacles")
    start, goal = (np.array(p) for p in query)
    if not scene.obstacles or min(min_distance(scene, np.array([start])), min_distance(scene, np.array([goal]))) < scene.clearance:
        return
    try:
        path = planner.shortest(start, goal)
    except PlanningError:
        event("no path")
        return  # a goal in a pocket the margins close off
    assert_legal(scene, path, start, goal)
    event("path checked")


def legal_points(n: int = 300) -> list[tuple[float, float]]:
    """Seeded points of the CUMCM scene at least the clearance from every obstacle."""
    scene, rng = default_scene(), np.random.default_rng(0)
    p = rng.uniform(0, 800, (3 * n, 2))
    return [tuple(q) for q in p[scene.clearance_at(p) >= scene.clearance][:n]]


point = mostly(mostly(st.sampled_from(legal_points()), st.tuples(st.floats(0, 800), st.floats(0, 800)), one_in=4))
heading = mostly(st.one_of(st.none(), st.floats(-10, 10), st.just(1e6)), st.sampled_from([math.nan, "1.0", True]))


@settings(FUZZ, max_examples=300)
@given(st.sampled_from(["shortest", "fastest", "tour"]), st.lists(point, min_size=2, max_size=4), heading)
def test_random_planner_queries(planner, kind, points, h):
    try:
        if kind == "tour":
            path = planner.tour(points, h)
        else:
            path = getattr(planner, kind)(*points[:2], h)
    except PlanningError as exc:
        assert "no legal" in str(exc) or "coincide" in str(exc)
        event(f"{kind}: no path")
        return
    except Exception as exc:  # noqa: BLE001
        refused(exc)
        event(f"{kind}: refused")
        return
    event(f"{kind}: path checked")
    pts = [np.asarray(p, float) for p in points] if kind == "tour" else [np.asarray(p, float) for p in points[:2]]
    assert_legal(planner.scene, path, pts[0], pts[-1], None if h is None else float(h))
    line = shapely.LineString(path.sample(0.25))
    for w in pts[1:-1]:  # chords sit up to 1e-3 off the arcs at this spacing
        assert line.distance(shapely.Point(w)) <= 1e-3
    if kind == "fastest":
        assert legal_time(path) == pytest.approx(path.duration(5.0), rel=1e-9)
        assert path.duration(5.0) >= math.dist(pts[0], pts[-1]) / 5.0 - 1e-9


def step_checks(env, obs, reward, terminated, info) -> None:
    assert env.observation_space.contains(obs) and math.isfinite(reward)
    x, y = env.pose[:2]
    # with the strict rules, a robot still driving (or arrived) is in a legal state, measured independently
    if env.terminate_on_violation and (not terminated or info["cause"] == "goal"):
        assert min_distance(env.scene, np.array([[x, y]])) >= env.scene.clearance - 1e-6
        x0, y0, x1, y1 = env.scene.bounds
        assert x0 - 1e-9 <= x <= x1 + 1e-9 and y0 - 1e-9 <= y <= y1 + 1e-9


# each option is bad one time in 30: an env with several options still gets built most of the time
env_kwargs = with_unknown_key(st.fixed_dictionaries({}, optional={
    "task": mostly(st.sampled_from(["O-A", "O-C", "random"]), st.just("O-D"), one_in=30),
    "obs_mode": mostly(st.sampled_from(["flat", "dict"]), st.just("pixels"), one_in=30),
    "control_period": mostly(st.floats(0.05, 3), one_in=30),
    "n_rays": mostly(st.integers(0, 40), st.sampled_from([-1, 2.5, True]), one_in=30),
    "lidar_fov_deg": mostly(st.floats(1, 360), st.floats(360.001, 1e4), one_in=30),
    "goal_tolerance": mostly(st.floats(0.1, 49.9), st.floats(50, 100), one_in=30),
    "time_limit_factor": mostly(st.floats(1, 5), st.floats(-1, 0.999), one_in=30),
    "terminate_on_violation": mostly(st.booleans(), st.just(1), one_in=30),
    "speed_limiter": mostly(st.booleans(), st.just("yes"), one_in=30),
    "start_heading": mostly(st.one_of(st.none(), st.just("random"), st.floats(-4, 4)), one_in=30),
    "shaping": mostly(st.floats(0, 2), one_in=30),
    "penalty": mostly(st.one_of(st.none(), st.floats(0, 1000)), one_in=30),
    "field_spacing": mostly(st.sampled_from([8.0, 16.0]), st.just(0.0), one_in=30),
    "optimal_time": mostly(st.sampled_from(["fastest", "shortest"]), st.just("best"), one_in=30),
    "scene": mostly(st.none(), st.sampled_from(["/nonexistent/scene.json", 3, {"obstacles": []}]), one_in=30),
}))
reset_options = with_unknown_key(st.fixed_dictionaries({}, optional={"start": point, "goal": point, "heading": heading}))
action = st.one_of(st.lists(st.floats(-2, 2), min_size=2, max_size=2).map(np.array),
                   st.sampled_from([np.array([np.nan, 0.0]), np.array([1.0]), np.zeros(3), "go", np.array([1j, 0])]))


@settings(FUZZ, max_examples=300)
@given(env_kwargs, reset_options, st.lists(action, min_size=1, max_size=15), st.integers(0, 2**16))
def test_random_env_options_resets_and_actions(kwargs, options, actions, seed):
    try:
        env = SweeperEnv(**kwargs)
        obs, info = env.reset(seed=seed, options=options)
    except Exception as exc:  # noqa: BLE001
        refused(exc)
        event("env refused")
        return
    assert env.observation_space.contains(obs)
    event("env reset")
    done = False
    for a in actions:
        try:
            obs, reward, terminated, truncated, info = env.step(a)
        except Exception as exc:  # noqa: BLE001
            assert isinstance(exc, RuntimeError) if done else isinstance(exc, ValueError), f"{type(exc).__name__}: {exc}"
            continue
        assert not done, "a step after the end was accepted"
        step_checks(env, obs, reward, terminated, info)
        done = terminated or truncated
        event("a step checked")


@pytest.fixture(scope="module")
def entry(tmp_path_factory):
    """A cache folder for this module, the O-A optimum's entry in it, and the entry's bytes."""
    folder = tmp_path_factory.mktemp("cache")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("SWEEPER_ENV_CACHE", str(folder))
        mp.setattr(optimum, "DISK_MIN_S", 0.0)  # O-A is quick: keep its entry on disk all the same
        scene, points, fresh, file = fresh_entry(folder)
        yield scene, points, fresh, file, file.read_bytes()
        optimum._fastest_cached.cache_clear()


def mutate(entry: dict, data) -> bytes:
    """The entry with one random edit: bytes flipped, cut short, or a payload value changed (and then
    perhaps the checksum recomputed, so only the consistency checks can tell)."""
    raw = json.dumps(entry).encode()
    how = data.draw(st.sampled_from(["flip", "cut", "value"]))
    if how == "flip":
        k = data.draw(st.integers(0, len(raw) - 1))
        return raw[:k] + bytes([raw[k] ^ data.draw(st.integers(1, 255))]) + raw[k + 1:]
    if how == "cut":
        return raw[:data.draw(st.integers(0, len(raw) - 1))]
    payload = entry["payload"]
    piece = data.draw(st.sampled_from(payload["pieces"]))
    key = data.draw(st.sampled_from(sorted(piece)))
    piece[key] = data.draw(st.sampled_from([None, "ccw", 0.0, 1e9, -1.0, [0.0, 0.0], [1.0, 2.0, 3.0]]))
    if data.draw(st.booleans()):
        entry["checksum"] = optimum._checksum(entry["key"], entry["query"], payload)
    return json.dumps(entry).encode()


@settings(FUZZ, max_examples=100)
@given(st.data())
def test_random_cache_damage_is_recomputed(entry, data):
    scene, points, fresh, file, good = entry
    file.write_bytes(mutate(json.loads(good), data))
    optimum._fastest_cached.cache_clear()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = optimum.fastest(scene, points, None)
    event("recomputed" if caught else "read back")
    if result != fresh:  # believed without a warning: it must still be a legal path with its own time
        path = Path.from_dicts(result["pieces"])
        assert_legal(scene, path, points[0], points[1])
        assert legal_time(path) == pytest.approx(result["time"], rel=1e-9)
    assert all(str(file) in str(w.message) for w in caught if issubclass(w.category, optimum.CacheWarning))



# -- the core's config and the info schema ------------------------------------------------------------

config_kwargs = with_unknown_key(st.fixed_dictionaries({}, optional={
    "task": mostly(st.sampled_from(["O-A", "O-B", "random"]), st.just("O-D")),
    "obs_mode": mostly(st.sampled_from(["flat", "dict", "goal"]), st.just("pixels")),
    "control_period": mostly(st.floats(0.05, 3)),
    "near_penalty": mostly(st.floats(0, 5)),
    "near_margin": mostly(st.floats(0.1, 20), st.floats(-5, 0)),
    "safety_margin": mostly(st.floats(0, 3), st.floats(-5, -0.01)),
    "route_hint": mostly(st.booleans(), st.just("on")),
    "max_episode_steps": mostly(st.one_of(st.none(), st.integers(1, 50)), st.sampled_from([0, -3, 2.5])),
    "field_spacing": mostly(st.sampled_from([8.0, 16.0]), st.sampled_from([0.0, 1e-3, -4.0])),
}))


@settings(FUZZ, max_examples=200)
@given(config_kwargs)
def test_random_configs_are_refused_by_name_or_equal_to_themselves(kwargs):
    from sweeper_env.env.config import EnvConfig

    try:
        config = EnvConfig.from_kwargs(**kwargs)
    except Exception as exc:  # noqa: BLE001
        refused(exc)
        event("config refused")
        return
    # one validated value object: built again from its own options it is equal (and hashes alike)
    again = config.replace()
    assert again == config and hash(again) == hash(config)
    event("config built")


def _kinds(info: dict) -> dict:
    """Each info entry's kind: numbers only (no text, no None, no NaN), so batching clients can stack them."""
    out = {}
    for key, value in info.items():
        a = np.asarray(value)
        assert a.dtype.kind in "biuf", f"{key}: {value!r} is not a number"
        assert np.isfinite(a.astype(float)).all(), f"{key}: {value!r}"
        out[key] = (a.dtype.kind if a.dtype.kind != "b" else "b", a.shape)
    return out


@settings(FUZZ, max_examples=60)
@given(config_kwargs, st.lists(st.tuples(st.floats(-1, 1), st.floats(-1, 1)), min_size=1, max_size=30),
       st.integers(0, 2**16))
def test_every_info_has_the_same_keys_and_kinds_single_and_vector(kwargs, actions, seed):
    from sweeper_env.env.core import info_keys
    from sweeper_env.env.vector import SweeperVectorEnv

    try:
        env = SweeperEnv(**kwargs)
        _, info = env.reset(seed=seed)
    except Exception as exc:  # noqa: BLE001
        refused(exc)
        return
    expected = list(info_keys()) + (["penalty"] if env.config.obs_mode == "goal" else [])
    assert list(info) == expected
    kinds = _kinds(info)
    venv = SweeperVectorEnv(2, **kwargs)
    _, vinfo = venv.reset(seed=seed)
    assert {k for k in vinfo if not k.startswith("_")} == set(expected)
    for a in actions:
        _, _, terminated, truncated, info = env.step(np.array(a))
        assert list(info) == expected and _kinds(info) == kinds  # the same keys, with the same kinds
        _, _, _, _, vinfo = venv.step(np.array([a, a]))
        assert {k for k in vinfo if not k.startswith("_")} == set(expected)
        assert all(vinfo[f"_{k}"].all() for k in expected)  # every sub-env has every key at every step
        if terminated or truncated:
            event(f"ended: {info['cause']}")
            break
    env.close()
    venv.close()
