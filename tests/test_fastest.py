"""Fastest paths on the query distribution users train on: every answer re-checked independently."""

import math
import subprocess
import sys

import numpy as np
import pytest

from independent import assert_legal, legal_time
from sweeper_env.planner import Planner, PlanningError
from sweeper_env.planner.fastest import RouteOptimiser, turns_from_path
from sweeper_env.scene import scene_from_dict


def random_queries(scene, n, seed):
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        a, b = rng.uniform(scene.bounds[:2], scene.bounds[2:], (2, 2))
        if scene.clearance_at(np.array([a, b])).min() < scene.clearance:
            continue
        out.append((a, b, None if len(out) % 2 == 0 else float(rng.uniform(-math.pi, math.pi))))
    return out


def check_fastest(planner, start, goal, heading=None):
    """The fastest path is legal, no slower than the shortest, and no faster than a straight dash."""
    scene = planner.scene
    path = planner.fastest(start, goal, heading)
    assert_legal(scene, path, start, goal, heading)
    t = legal_time(path, scene.max_speed)
    assert t <= legal_time(planner.shortest(start, goal, heading), scene.max_speed) + 1e-9
    assert t >= np.hypot(*(np.asarray(goal) - start)) / scene.max_speed - 1e-9
    return path, t


def test_200_seeded_random_queries(planner):
    no_path = 0
    for start, goal, heading in random_queries(planner.scene, 200, seed=11):
        try:
            check_fastest(planner, start, goal, heading)
        except PlanningError as exc:
            # only a start heading can leave no legal path (facing a wall or a margin up close); then the
            # shortest path agrees, and the same start without a heading has a path
            assert heading is not None and "heading" in str(exc)
            with pytest.raises(PlanningError):
                planner.shortest(start, goal, heading)
            planner.shortest(start, goal)
            no_path += 1
    assert no_path <= 20


def test_straight_line_queries(planner):
    path, t = check_fastest(planner, np.array([0.0, 0.0]), np.array([50.0, 0.0]))
    assert len(path.pieces) == 1 and t == pytest.approx(10.0, abs=1e-12)
    path, t = check_fastest(planner, np.array([0.0, 0.0]), np.array([50.0, 0.0]), heading=0.0)
    assert len(path.pieces) == 1 and t == pytest.approx(10.0, abs=1e-12)
    check_fastest(planner, np.array([250.0, 250.0]), np.array([300.0, 300.0]))


def test_scene_without_obstacles():
    planner = Planner(scene_from_dict({"bounds": [0, 0, 100, 100], "obstacles": []}))
    path, t = check_fastest(planner, np.array([10.0, 10.0]), np.array([90.0, 90.0]))
    assert t == pytest.approx(math.hypot(80, 80) / 5, abs=1e-12)
    for heading in (math.pi / 2, math.pi, -math.pi / 2):
        check_fastest(planner, np.array([50.0, 50.0]), np.array([50.0, 20.0]), heading)


@pytest.mark.parametrize("goal", [(255, 252), (252, 258), (258, 262), (245, 250), (250, 265), (251, 250)])
def test_goals_close_to_a_start_pose(planner, goal):
    # goals inside or beside the start's turning circles: the turn-turn (CC) case of the shortest path
    start = np.array([250.0, 250.0])
    shortest = planner.shortest(start, goal, 0.0)
    assert_legal(planner.scene, shortest, start, goal, 0.0)
    check_fastest(planner, start, np.array(goal, float), 0.0)


def test_heading_into_a_wall_is_a_named_planning_error(planner):
    with pytest.raises(PlanningError, match="heading 3.14159"):
        planner.fastest((5, 400), (100, 400), math.pi)
    check_fastest(planner, np.array([15.0, 400.0]), np.array([100.0, 400.0]), math.pi)


def test_route_choice_changes_the_answer(planner):
    # the fastest path takes another corner sequence than the shortest path's
    start, goal = np.array([377.90012786, 78.52671026]), np.array([138.45433, 443.37540165])
    path, t = check_fastest(planner, start, goal)
    shortest = planner.shortest(start, goal)
    along = RouteOptimiser(planner.scene, start, goal, turns_from_path(shortest, planner.graph, goal=goal))
    along.solve(1)
    along.solve(3)
    assert along.path is not None and t < legal_time(along.path) - 1e-3


def test_paper_tasks_do_not_regress(planner, scene):
    o = scene.point("O")
    for name, bound in (("A", 94.2275), ("B", 170.85), ("C", 217.67)):
        _, t = check_fastest(planner, o, scene.point(name))
        assert t <= bound
    pts = [scene.point(k) for k in "OABCO"]
    tour = planner.fastest_tour(pts)
    assert_legal(scene, tour, pts[0], pts[-1])
    samples = tour.sample(0.05)
    for w in pts[1:-1]:
        assert np.hypot(*(samples - w).T).min() < 0.05
    assert legal_time(tour) <= 546.43
    assert legal_time(tour) <= legal_time(planner.tour(pts)) + 1e-9


def test_cli_answers_a_straight_query():
    out = subprocess.run([sys.executable, "-m", "sweeper_env.planner", "--from", "0,0", "--to", "50,0"],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "query       fastest        50.00    10.0000" in out.stdout


def _evaluations(planner, monkeypatch):
    """(model, x) of every evaluation the optimiser asks for on 12 random queries (half with a heading) and
    the CUMCM tour: SLSQP's iterates, its scaling's probes, first points, of every circle kind."""
    from sweeper_env.planner import route

    seen = []
    evaluate = route.RouteModel.evaluate

    def recording(self, x):
        seen.append((self, np.array(x, dtype=float)))
        return evaluate(self, x)

    monkeypatch.setattr(route.RouteModel, "evaluate", recording)
    for start, goal, heading in random_queries(planner.scene, 12, seed=23):
        try:
            planner.fastest(start, goal, heading)
        except PlanningError:
            pass
    planner.fastest_tour([np.zeros(2), np.array([300.0, 300.0]), np.array([100.0, 700.0]), np.array([700.0, 640.0]),
                          np.zeros(2)])
    monkeypatch.undo()
    return seen


def test_a_routes_compiled_time_equals_the_array_passes_and_its_gradient_the_times_slope(planner, monkeypatch):
    from sweeper_env import kernels
    from sweeper_env.planner import route

    seen = _evaluations(planner, monkeypatch)
    kinds = set()
    for model, _ in seen:
        kinds |= set(model.kind.tolist())
    assert len(seen) > 1000 and kinds >= {route._POINT, route._START, route._CORNER, route._WAYPOINT, route._CHAIN}
    if kernels.AVAILABLE:
        for model, x in seen:
            fast, ref = model._evaluate_compiled(x), model.evaluate_numpy(x)
            assert fast.keys() == ref.keys()
            for key, want in ref.items():
                np.testing.assert_array_equal(fast[key], want, err_msg=key)  # bit for bit
    # the gradient and the constraints' Jacobian against central differences of the reference's values
    rng = np.random.default_rng(0)
    checked = 0
    for model, x in (seen[i] for i in rng.choice(len(seen), 150, replace=False)):
        e = model.evaluate(x)
        if model.n_params == 0 or e["L2"].min() < 1e-3:  # a tangent of length ~0: the time has a kink there
            continue
        h = 1e-6 * np.maximum(1.0, np.abs(x))
        for i in range(model.n_params):
            up, down = x.copy(), x.copy()
            up[i] += h[i]
            down[i] -= h[i]
            hi, lo = model.evaluate_numpy(up), model.evaluate_numpy(down)
            np.testing.assert_allclose(e["grad"][i], (hi["time"] - lo["time"]) / (2 * h[i]), rtol=1e-5, atol=1e-6)
            np.testing.assert_allclose(e["cons_jac"][:, i], (hi["cons"] - lo["cons"]) / (2 * h[i]), rtol=1e-5, atol=1e-4)
        checked += 1
    assert checked >= 100


def test_the_route_kernels_sum_is_numpys_to_the_last_bit():
    from sweeper_env.kernels import route

    rng = np.random.default_rng(4)
    for n in [*range(300), 1000, 4097]:  # numpy's blocks of eight, its tail, and its halves beyond 128
        a = rng.standard_normal(n) * 10.0 ** rng.uniform(-3, 3, n)
        assert route._pairwise_sum(a) == a.sum(), n
