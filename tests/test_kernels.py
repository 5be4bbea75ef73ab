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
