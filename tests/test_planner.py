"""Planner output checked against independent computation (shapely, dense sampling, visibility graphs)."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from independent import VisibilityBound, assert_legal, legal_time
from sweeper_env.planner import PlanningError
from sweeper_env.scene import SceneError

TOL = 1e-6


@pytest.fixture(scope="module")
def lower(scene):
    return VisibilityBound(scene, outer=False)


@pytest.fixture(scope="module")
def upper(scene):
    return VisibilityBound(scene, outer=True)


@pytest.mark.parametrize("goal", ["A", "B", "C"])
def test_task_paths_are_legal_and_bracketed(scene, planner, lower, upper, goal):
    o, g = scene.point("O"), scene.point(goal)
    path = planner.shortest(o, g)
    assert_legal(scene, path, o, g)
    assert lower.length(o, g) - TOL <= path.length <= upper.length(o, g) + TOL
    assert abs(np.sum(np.hypot(*np.diff(path.sample(0.05), axis=0).T)) - path.length) < 1e-3


def test_paper_values_and_better(scene, planner):
    o = scene.point("O")
    assert round(planner.shortest(o, scene.point("A")).length, 2) == 471.04
    assert round(planner.shortest(o, scene.point("B")).length, 2) == 853.70
    assert planner.shortest(o, scene.point("C")).length < 1092.6


def test_smooth_tour_is_legal_and_longer_than_cornered(scene, planner, lower, upper):
    pts = [scene.point(k) for k in "OABCO"]
    tour = planner.tour(pts)
    assert_legal(scene, tour, pts[0], pts[-1])
    samples = tour.sample(0.05)
    for w in pts[1:-1]:
        assert np.hypot(*(samples - w).T).min() < 0.05  # passes every waypoint
    cornered = sum(upper.length(a, b) for a, b in zip(pts, pts[1:]))
    cornered_low = sum(lower.length(a, b) for a, b in zip(pts, pts[1:]))
    assert planner.cornered_tour(pts).length <= cornered + TOL
    assert tour.length > cornered  # smooth turns at A, B, C cost length
    assert cornered_low <= planner.cornered_tour(pts).length + TOL
    assert tour.length < 2718.1 + 20  # the paper's impossible 2718.1 is below the cornered tour


legal_point = st.tuples(st.floats(0, 800), st.floats(0, 800))


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(legal_point, legal_point)
def test_random_pairs_are_bracketed(scene, planner, lower, upper, a, b):
    a, b = np.array(a), np.array(b)
    if scene.clearance_at(np.array([a, b])).min() < scene.clearance or np.hypot(*(a - b)) < 1e-6:
        return
    lo, hi = lower.length(a, b), upper.length(a, b)
    try:
        path = planner.shortest(a, b)
    except PlanningError:
        assert not np.isfinite(hi)
        return
    assert_legal(scene, path, a, b)
    assert lo - TOL <= path.length <= hi + TOL


@pytest.mark.parametrize("heading_deg", [0, 90, 45, 200, -30])
def test_start_heading_is_respected(scene, planner, heading_deg):
    o, a = scene.point("O") + np.array([20.0, 20.0]), scene.point("A")
    h = math.radians(heading_deg)
    path = planner.shortest(o, a, heading_rad=h)
    assert_legal(scene, path, o, a, heading=h)
    assert path.length >= planner.shortest(o, a).length - TOL


def test_fastest_o_a_beats_the_quoted_time_legally(scene, planner):
    o, a = scene.point("O"), scene.point("A")
    path = planner.fastest(o, a)
    assert_legal(scene, path, o, a)
    t = legal_time(path)
    assert abs(t - path.duration(5.0)) < 1e-9
    assert t <= 94.23
    assert t < legal_time(planner.shortest(o, a))


def test_fastest_with_heading_is_legal(scene, planner):
    o, a = scene.point("O") + np.array([20.0, 20.0]), scene.point("A")
    h = math.radians(90)
    path = planner.fastest(o, a, heading_rad=h, arcs_per_turn=1)
    assert_legal(scene, path, o, a, heading=h)
    assert legal_time(path) <= legal_time(planner.shortest(o, a, heading_rad=h)) + 1e-9


def test_goal_inside_margin_is_named(planner):
    with pytest.raises(SceneError, match="goal .* obstacle 5"):
        planner.shortest((0, 0), (150, 150))


def test_distance_to_go_is_bracketed_and_field_within_its_bound(scene, planner, lower, upper):
    goal = scene.point("C")
    exact = planner.goal_distances(goal)
    rng = np.random.default_rng(3)
    pts = rng.uniform(0, 800, (400, 2))
    pts = pts[scene.clearance_at(pts) >= scene.clearance][:60]
    d = exact(pts)
    for p, v in zip(pts, d):
        assert lower.length(p, goal) - TOL <= v <= upper.length(p, goal) + TOL
    field = planner.distance_field(goal, spacing=8.0)
    # Where a whole grid cell is free, the distance is 1-Lipschitz over it, so bilinear error <= h * sqrt(2).
    h = field.spacing
    corner = np.floor(pts / h) * h
    free = scene.clearance_at(corner + h / 2) >= scene.clearance + h / np.sqrt(2)
    assert free.sum() > 20
    assert np.all(np.abs(field(pts[free]) - d[free]) <= h * np.sqrt(2) + 1e-9)
    assert all(abs(field.at(*p) - v) < 1e-9 for p, v in zip(pts[free], field(pts[free])))


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "sweeper_env.planner", *args], capture_output=True, text=True, timeout=600)


def test_cli_json_layout():
    out = run_cli("--json", "--kinds", "shortest", "--tasks", "O-A,O-A-B-C-O")
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    assert [r["task"] for r in data["results"]] == ["O-A", "O-A-B-C-O"]
    for r in data["results"]:
        assert r["kind"] == "shortest" and r["length"] > 0 and r["time"] > 0
        for piece in r["pieces"]:
            assert piece["type"] in ("line", "arc")
            if piece["type"] == "arc":
                assert piece["direction"] in ("ccw", "cw") and piece["radius"] >= 10
                assert set(piece) == {"type", "center", "radius", "start", "end", "direction"}
            else:
                assert set(piece) == {"type", "start", "end"}
        # pieces join up end to start
        for a, b in zip(r["pieces"], r["pieces"][1:]):
            assert np.allclose(a["end"], b["start"], atol=1e-6)


def test_cli_query_plot_and_errors(tmp_path):
    png = tmp_path / "p.png"
    out = run_cli("--from", "20,20", "--to", "700,640", "--heading", "45", "--kinds", "shortest", "--plot", str(png))
    assert out.returncode == 0, out.stderr
    assert "query" in out.stdout and png.stat().st_size > 10_000
    bad = run_cli("--from", "0,0", "--to", "150,150")
    assert bad.returncode == 2 and "goal" in bad.stderr and "obstacle 5" in bad.stderr


def test_tour_distance_adds_the_remaining_legs(scene, planner, lower, upper):
    pts = [scene.point(k) for k in "OABCO"]
    td = planner.tour_distance(pts, spacing=16.0)
    legs = [planner.shortest(a, b).length for a, b in zip(pts, pts[1:])]
    # at each waypoint, the distance to go is the rest of the tour's legs (exactly, at the waypoint itself)
    for k in range(1, len(pts) - 1):
        rest = sum(legs[k:])
        assert abs(td.rest[k - 1] - rest) < 1e-6
        assert td.at(*pts[k], stage=k) <= rest + 16.0 * np.sqrt(2) + 1e-9
        assert td.at(*pts[k], stage=k) >= sum(lower.length(a, b) for a, b in zip(pts[k:], pts[k + 1:])) - 16.0 * np.sqrt(2)
    assert td.rest[-1] == 0.0


def test_path_json_round_trip(planner, scene):
    from sweeper_env.planner import Path

    path = planner.fastest(scene.point("O"), scene.point("A"), arcs_per_turn=1)
    back = Path.from_dicts(path.to_dicts())
    assert abs(back.length - path.length) < 1e-9 and abs(back.duration(5) - path.duration(5)) < 1e-9
    assert np.allclose(back.sample(1.0), path.sample(1.0), atol=1e-9)


def test_an_episodes_shortest_and_fastest_path_share_one_augmented_graph(planner):
    import pickle

    from sweeper_env.planner.graph import point_terminal, pose_terminal

    graph, rmin = planner.graph, planner.scene.min_turn_radius
    start, goal, heading = np.array([20.0, 30.0]), np.array([700.0, 640.0]), 0.4
    q = graph.query([pose_terminal(start, heading, rmin)], [point_terminal(goal)])
    # equal terminals, built anew: the same augmented graph; another goal: another one
    assert graph.query([pose_terminal(start.copy(), heading, rmin)], [point_terminal(goal.copy())]) is q
    assert graph.query([pose_terminal(start, heading, rmin)], [point_terminal(goal + [1e-6, 0.0])]) is not q
    for k in range(graph.QUERIES_KEPT):  # the oldest are forgotten
        graph.query([point_terminal(start + k)], [point_terminal(goal)])
    assert graph.query([pose_terminal(start, heading, rmin)], [point_terminal(goal)]) is not q
    # what is kept never changes an answer: a copy of the planner (which keeps nothing) gives the same paths
    shortest, fastest = planner.shortest(start, goal, heading), planner.fastest(start, goal, heading)
    copy = pickle.loads(pickle.dumps(planner))
    assert copy.graph.query([point_terminal(start)], [point_terminal(goal)]) is not graph.query(
        [point_terminal(start)], [point_terminal(goal)])
    assert copy.shortest(start, goal, heading).to_dicts() == shortest.to_dicts()
    assert copy.fastest(start, goal, heading).to_dicts() == fastest.to_dicts()
