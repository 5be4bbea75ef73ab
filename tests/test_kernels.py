"""The compiled kernels (numba, when installed) against the numpy code they replace, on random inputs."""

import math

import numpy as np
import pytest

from sweeper_env import geometry, kernels
from sweeper_env.scene import default_scene
from sweeper_env.world import World

pytestmark = pytest.mark.skipif(not kernels.AVAILABLE, reason="numba is not installed (pip install 'sweeper-env[fast]')")


@pytest.fixture
def numpy_only(monkeypatch):
    def run(fn, *args):
        monkeypatch.setattr(kernels, "AVAILABLE", False)
        try:
            return fn(*args)
        finally:
            monkeypatch.setattr(kernels, "AVAILABLE", True)
    return run


def test_segment_and_arc_clearances_equal_numpy(numpy_only):
    scene = default_scene()
    rng = np.random.default_rng(0)
    a = rng.uniform(0, 800, (3000, 2))
    b = a + rng.uniform(-60, 60, (3000, 2))
    assert np.allclose(geometry.min_clearance_segments(scene, a, b, 11.0),
                       numpy_only(geometry.min_clearance_segments, scene, a, b, 11.0), rtol=0, atol=1e-9, equal_nan=True)
    centre, radius = rng.uniform(0, 800, (3000, 2)), rng.uniform(10, 40, 3000)
    start, sweep = rng.uniform(-math.pi, math.pi, 3000), rng.uniform(-2, 2, 3000)
    fast = geometry.min_clearance_arcs(scene, centre, radius, start, sweep, 11.0)
    slow = numpy_only(geometry.min_clearance_arcs, scene, centre, radius, start, sweep, 11.0)
    assert np.array_equal(np.isfinite(fast), np.isfinite(slow))
    assert np.allclose(fast[np.isfinite(fast)], slow[np.isfinite(slow)], rtol=0, atol=1e-9)
    assert (fast < 10).sum() > 100  # the sample does meet obstacles


def test_lidar_and_point_clearance_equal_numpy(numpy_only):
    world = World(default_scene())
    rng = np.random.default_rng(1)
    p = rng.uniform(0, 800, (2000, 2))
    h = rng.uniform(-math.pi, math.pi, 2000)
    here = world.clearances(p)
    assert np.allclose(here, numpy_only(world.clearances, p), rtol=0, atol=1e-9)
    assert (here < 0).sum() > 50  # some points inside obstacles: the signed case is covered
    fast = world.lidars(p[:, 0], p[:, 1], h, 32, 200.0, 2 * math.pi, here >= 0)
    slow = numpy_only(world.lidars, p[:, 0], p[:, 1], h, 32, 200.0, 2 * math.pi, here >= 0)
    assert np.allclose(fast, slow, rtol=0, atol=1e-9)


def test_segment_clear_answers_as_the_exact_clearance_does():
    """The early-stopping check of one segment against a clearance equals ``exact clearance >= limit``, also for
    segments tangent to a margin (exactly at the clearance, as a route's legs are) and on a scene with discs."""
    from sweeper_env.planner import planner_for
    from sweeper_env.scene import scene_distribution

    for scene in (default_scene(), scene_distribution("random-dense").draw(7)):
        graph = planner_for(scene).graph
        rng = np.random.default_rng(2)
        a = rng.uniform(0, 800, (4000, 2))
        b = a + rng.uniform(-500, 500, (4000, 2))
        # tangents from random points onto clearance circles: their distance to that corner is the clearance
        c = rng.integers(0, len(graph.radii), 2000)
        _, t, _, ok = geometry.bitangents(a[:2000], 0.0, 1.0, graph.centers[c], graph.radii[c], 1.0)
        a, b = np.vstack([a, a[:2000][ok]]), np.vstack([b, t[ok]])
        limit = scene.clearance - 1e-9
        exact = geometry.min_clearance_segments(scene, a, b, scene.clearance) >= limit
        arrays = geometry.kernel_arrays(scene)
        quick = np.array([kernels.segment_clear(*p, *q, scene.clearance, limit, *arrays) for p, q in zip(a, b)])
        assert np.array_equal(quick, exact)
        assert 0.1 * len(a) < exact.sum() < 0.9 * len(a)


def test_straight_motions_at_once_equal_one_by_one():
    from sweeper_env.pieces import Line

    world = World(default_scene())
    rng = np.random.default_rng(4)
    a = rng.uniform(0, 800, (500, 2))
    b = a + rng.uniform(-15, 15, (500, 2))
    one = np.array([world.motion_clearance(Line(p, q)) for p, q in zip(a, b)])
    assert np.array_equal(world.segment_clearances(a, b), one)
    assert np.isfinite(one).sum() > 20 and np.isinf(one).sum() > 20
