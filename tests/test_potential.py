"""The per-goal shaping potential: exact at its grid points, within spacing x sqrt(2) in free cells, and
the same for every goal a random task draws (not only the paper's)."""

import numpy as np
import pytest

from independent import VisibilityBound
from sweeper_env.planner.potential import Departures, GoalPotential


def random_goals(scene, n, seed):
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        g = rng.uniform(scene.bounds[:2], scene.bounds[2:])
        if scene.clearance_at(g[None])[0] >= scene.clearance:
            out.append(g)
    return out


@pytest.fixture(scope="module")
def departures(planner):
    return Departures(planner.graph, 8.0)


def test_grid_values_are_the_exact_distances(planner, scene, departures):
    rng = np.random.default_rng(5)
    for goal in random_goals(scene, 6, seed=2) + [scene.point("C")]:
        potential = GoalPotential(departures, goal)
        index = rng.integers(0, departures.shape[0] * departures.shape[1], 250)
        values = potential.grid_values(index)
        exact = planner.goal_distances(goal)(departures.point(index))
        assert np.array_equal(np.isfinite(values), np.isfinite(exact))  # inf exactly inside the margins
        finite = np.isfinite(exact)
        assert finite.sum() > 150
        assert np.allclose(values[finite], exact[finite], rtol=0, atol=1e-9)


def test_grid_values_lie_between_independent_visibility_bounds(planner, scene, departures):
    lower, upper = VisibilityBound(scene, outer=False), VisibilityBound(scene, outer=True)
    goal = random_goals(scene, 1, seed=9)[0]
    potential = GoalPotential(departures, goal)
    rng = np.random.default_rng(1)
    index = rng.integers(0, departures.shape[0] * departures.shape[1], 80)
    values = potential.grid_values(index)
    for p, v in zip(departures.point(index), values):
        if np.isfinite(v):
            assert lower.length(p, goal) - 1e-6 <= v <= upper.length(p, goal) + 1e-6


def test_bilinear_error_is_bounded_in_free_cells(planner, scene, departures):
    rng = np.random.default_rng(7)
    h = departures.spacing
    for goal in random_goals(scene, 4, seed=4):
        potential = GoalPotential(departures, goal)
        pts = rng.uniform(0, 800, (1500, 2))
        pts = pts[scene.clearance_at(pts) >= scene.clearance][:300]
        corner = np.floor(pts / h) * h
        # a cell whose every point keeps the clearance: the distance is 1-Lipschitz over it
        free = scene.clearance_at(corner + h / 2) >= scene.clearance + h / np.sqrt(2)
        exact = planner.goal_distances(goal)(pts)
        field = potential(pts)
        assert free.sum() > 100
        assert np.all(np.abs(field[free] - exact[free]) <= h * np.sqrt(2) + 1e-9)
        # the scalar path is the vectorised one
        assert all(abs(potential.at(*p) - v) < 1e-9 for p, v in zip(pts[:50], field[:50]))


def test_random_task_episode_starts_from_its_potential():
    from sweeper_env.env import SweeperEnv

    env = SweeperEnv(task="random", optimal_time="shortest")
    for seed in range(5):
        env.reset(seed=seed)
        ep = env.episode
        assert ep.start_distance == pytest.approx(ep.distance_to_go.at(*ep.start, 0))
        assert ep.time_limit >= env.time_limit_factor * ep.start_distance / env.v0
        assert ep.penalty == pytest.approx(ep.time_limit + 1.0)


def _departures_of(dense: bool, scene):
    from sweeper_env.planner import planner_for
    from sweeper_env.scene import scene_distribution

    drawn = scene_distribution("random-dense").draw(1000003) if dense else scene
    return Departures(planner_for(drawn).graph, 8.0, all_pairs=not dense)


@pytest.mark.parametrize("dense", [False, True], ids=["cumcm", "dense-scene"])
def test_compiled_grid_values_and_last_legs_equal_the_numpy_passes(scene, dense):
    """The compiled loops of a potential (the last legs onto each goal, and the grid values) give the numpy
    reference's numbers bit for bit, on the CUMCM scene (all-pairs node table) and on a drawn dense scene
    (a Dijkstra per goal), for legal goals, goals inside margins and at the walls."""
    from sweeper_env import kernels
    from sweeper_env.planner.potential import _last_legs, grid_values

    if not kernels.AVAILABLE:
        pytest.skip("numba is off: there is one implementation")
    dep = _departures_of(dense, scene)
    rng = np.random.default_rng(3)
    goals = np.vstack([random_goals(dep.scene, 10, seed=8), rng.uniform(0, 800, (4, 2)), [[0.0, 0.0], [800.0, 400.0]]])
    compiled, reference = _last_legs(dep, goals, compiled=True), _last_legs(dep, goals, compiled=False)
    for a, b in zip(compiled, reference):
        for x, y in zip(a, b):
            assert np.array_equal(x, y, equal_nan=True)
    pots = GoalPotential.many(dep, goals)
    point = rng.integers(0, dep.shape[0] * dep.shape[1], 2500 * len(goals))
    owner = np.repeat(np.arange(len(goals)), 2500)
    at = dep.ensure(point)
    value_c, pick_c = grid_values(dep, point, at, owner, pots, compiled=True)
    value_n, pick_n = grid_values(dep, point, at, owner, pots, compiled=False)
    assert np.array_equal(value_c, value_n) and np.array_equal(pick_c, pick_n)
    finite = np.isfinite(value_n)
    assert 0.3 * len(point) < finite.sum() < len(point)  # both kinds of grid point were compared
    assert (pick_n[finite] >= 0).any() and (pick_n[finite] == -1).any()  # routes round circles and straight ones


@pytest.mark.parametrize("dense", [False, True], ids=["cumcm", "dense-scene"])
def test_route_corners_are_legal_tangent_points_or_the_goal(scene, dense):
    """Where a grid point's shortest route first touches a clearance circle (the route hint), checked
    independently: the goal itself where the route is the straight segment (then the value is its length), else a
    point on a clearance circle, reached by a legal segment (dense samples) tangent to the circle there."""
    from independent import min_distance
    from sweeper_env.planner.potential import route_corners

    dep = _departures_of(dense, scene)
    sc = dep.scene
    rng = np.random.default_rng(4)
    seen = {"goal": 0, "circle": 0}
    for goal in random_goals(sc, 5, seed=12):
        pot = GoalPotential(dep, goal)
        index = rng.integers(0, dep.shape[0] * dep.shape[1], 60)
        values = pot.grid_values(index)
        corners = route_corners(dep, index, pot.pick[index], np.tile(goal, (len(index), 1)))
        assert np.array_equal(np.isnan(corners).any(axis=1), ~np.isfinite(values))
        for p, c, v, pick in zip(dep.point(index), corners, values, pot.pick[index]):
            if not np.isfinite(v):
                continue
            samples = p + np.linspace(0, 1, 400)[:, None] * (c - p)  # the first leg, every 2 units or closer
            assert min_distance(sc, samples) >= sc.clearance - 1e-6
            if pick == -1:
                assert np.array_equal(c, goal) and v == pytest.approx(np.hypot(*(goal - p)), abs=1e-9)
                seen["goal"] += 1
            else:
                centre, radius = dep.graph.centers[pick // 2], dep.graph.radii[pick // 2]
                assert np.hypot(*(c - centre)) == pytest.approx(radius, abs=1e-7)
                if np.hypot(*(c - p)) > 1e-6:  # the segment arrives tangentially: perpendicular to the radius
                    assert abs(np.dot((c - p) / np.hypot(*(c - p)), (c - centre) / radius)) < 1e-6
                assert np.hypot(*(c - p)) <= v + 1e-9  # the first leg is part of the route
                seen["circle"] += 1
    assert seen["goal"] > 5 and seen["circle"] > 5


def _cut_poses(scene, n, seed):
    """Poses beside margins and walls, facing every way, with a legal goal each: where the heading draw asks
    the planner whether a path leaves (one or both turning circles cut)."""
    rng = np.random.default_rng(seed)
    goals = random_goals(scene, 20, seed + 1)
    out = []
    while len(out) < n:
        p = rng.uniform(scene.bounds[:2], scene.bounds[2:])
        c = scene.clearance_at(p[None])[0]
        near_wall = min(p - scene.bounds[:2]).min() < 12 or min(scene.bounds[2:] - p) < 12
        if c >= scene.clearance and (c < scene.clearance + 15 or near_wall):
            out.append((p, goals[len(out) % len(goals)], float(rng.uniform(-np.pi, np.pi))))
    return out


@pytest.mark.parametrize("dense", [False, True], ids=["cumcm", "dense-scene"])
def test_a_sure_path_from_a_pose_is_one_the_full_query_finds(scene, dense):
    """``reaches_from`` (the heading draw's quick answer) says True only where the planner's full query from
    the pose finds a path; it finds most of them, and its compiled loop answers as its numpy passes do."""
    from sweeper_env import kernels
    from sweeper_env.planner import planner_for
    from sweeper_env.planner.graph import pose_terminal
    from sweeper_env.planner.potential import _last_legs, reaches_from

    dep = _departures_of(dense, scene)
    sc, planner = dep.scene, planner_for(dep.scene)
    found = sure = 0
    for p, goal, h in _cut_poses(sc, 300 if dense else 600, seed=31):
        to_goal = _last_legs(dep, goal[None])[0][0]
        circles = pose_terminal(p, h, sc.min_turn_radius)
        quick = reaches_from(dep, to_goal, circles, compiled=False)
        if kernels.AVAILABLE:
            assert reaches_from(dep, to_goal, circles, compiled=True) == quick, (p, goal, h)
        full = planner.reachable(p, goal, h)
        assert full or not quick, (p, goal, h)
        assert planner.reachable(p, goal, h, dep) == full
        found += full
        sure += quick
    assert sure >= 0.8 * found and found > 100


def test_missing_blocks_compiled_equals_the_array_passes(departures):
    """The grid points a step must fill (the blocks round the robots' cells that their rows lack), as one compiled
    loop and as array passes: the same points, cells and order, at the grid's edges too."""
    from sweeper_env import kernels
    from sweeper_env.planner.potential import missing_blocks

    if not kernels.AVAILABLE:
        pytest.skip("numba is off: there is one implementation")
    nx, ny = departures.shape
    rng = np.random.default_rng(6)
    matrix = rng.uniform(0, 1, (5, nx * ny))
    matrix[rng.uniform(0, 1, matrix.shape) < 0.4] = np.nan
    i = np.r_[rng.integers(0, nx - 1, 40), 0, nx - 2, 0, nx - 2]
    j = np.r_[rng.integers(0, ny - 1, 40), 0, ny - 2, ny - 2, 0]
    rows = rng.integers(0, 5, len(i))
    for reach in (1, 2, 3):
        compiled = missing_blocks(departures, matrix, rows, i, j, reach, compiled=True)
        reference = missing_blocks(departures, matrix, rows, i, j, reach, compiled=False)
        for a, b in zip(compiled, reference):
            assert np.array_equal(a, b)
        point, owner, live = reference
        assert np.isnan(matrix[rows[live][owner], point]).all() and len(point) > 50
