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
