"""The planner's exact distance functions against shapely and dense sampling."""

import math

import numpy as np
import pytest
import shapely
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from independent import shapely_obstacles
from sweeper_env import geometry
from sweeper_env.scene.generate import random_scene

coord = st.floats(-50, 50, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(coord, coord, coord, coord, coord, coord, coord, coord)
def test_segment_segment_distance_matches_shapely(a, b, c, d, e, f, g, h):
    assume(np.hypot(a - c, b - d) > 1e-6 and np.hypot(e - g, f - h) > 1e-6)  # shapely: a point is no line
    exact = geometry.segment_segment_distance(np.array([a, b]), np.array([c, d]), np.array([e, f]), np.array([g, h]))
    ref = shapely.LineString([(a, b), (c, d)]).distance(shapely.LineString([(e, f), (g, h)]))
    assert abs(exact - ref) < 1e-7
    # the component-form kernel the planner's clearance checks run
    fast = geometry._segment_pair_distance(np.array([[a, b]]), np.array([[c, d]]), np.array([[e, f]]), np.array([[g, h]]))
    assert abs(fast[0] - ref) < 1e-7


@settings(max_examples=200, deadline=None)
@given(coord, coord, st.floats(1, 30), st.floats(-4, 4), st.floats(-6, 6), coord, coord, coord, coord)
def test_arc_segment_distance_matches_dense_sampling(cx, cy, r, a0, sw, e, f, g, h):
    assume(np.hypot(e - g, f - h) > 1e-6)
    exact = geometry.arc_segment_distance(np.array([cx, cy]), r, a0, sw, np.array([e, f]), np.array([g, h]))
    ang = a0 + sw * np.linspace(0, 1, 20001)
    pts = np.stack([cx + r * np.cos(ang), cy + r * np.sin(ang)], 1)
    sampled = shapely.distance(shapely.LineString([(e, f), (g, h)]), shapely.points(pts)).min()
    # sampling can only overestimate; its step bounds how much
    step = abs(sw) * r / 20000
    assert exact <= sampled + 1e-7
    assert sampled - exact <= step + 1e-7
    fast = geometry._arc_pair_distance(
        np.array([cx]), np.array([cy]), np.array([r]), np.array([a0]), np.array([sw]), np.array([[e, f]]), np.array([[g, h]])
    )
    assert abs(fast[0] - exact) < 1e-7


@settings(max_examples=200, deadline=None)
@given(coord, coord, st.floats(0, 20), st.sampled_from([1.0, -1.0]), coord, coord, st.floats(0, 20), st.sampled_from([1.0, -1.0]))
def test_bitangent_is_tangent_and_oriented(x1, y1, r1, d1, x2, y2, r2, d2):
    c1, c2 = np.array([x1, y1]), np.array([x2, y2])
    t1, t2, u, ok = geometry.bitangents(c1, r1, d1, c2, r2, d2)
    if not ok:
        return
    assert abs(np.hypot(*(t1 - c1)) - r1) < 1e-7 and abs(np.hypot(*(t2 - c2)) - r2) < 1e-7
    # the line t1 -> t2 runs along u, perpendicular to both radii
    assert np.dot(t2 - t1, u) >= -1e-9
    if r1 > 1e-6:
        assert abs(np.dot(t1 - c1, u)) < 1e-6
        # rotation sense: the centre is on the left for ccw (d=+1), on the right for cw
        assert np.sign(geometry.cross(u, c1 - t1)) == d1
    if r2 > 1e-6:
        assert abs(np.dot(t2 - c2, u)) < 1e-6
        assert np.sign(geometry.cross(u, c2 - t2)) == d2


def test_scene_distances_match_shapely(scene):
    rng = np.random.default_rng(1)
    pts = rng.uniform(0, 800, (500, 2))
    d = scene.obstacle_distances(pts)
    for k, (kind, shape) in enumerate(shapely_obstacles(scene)):
        if kind == "polygon":
            ref = shapely.distance(shape, shapely.points(pts))
        else:
            center, radius = shape
            ref = np.maximum(np.hypot(*(pts - center).T) - radius, 0)
        assert np.allclose(d[:, k], ref, atol=1e-9)


@pytest.mark.parametrize("n", [12, 200])
def test_grid_broadphase_finds_the_dense_pairs(monkeypatch, n):
    scene = random_scene(n, 7)
    rng = np.random.default_rng(n)
    side = scene.bounds[2]
    a = rng.uniform(-50, side + 50, (2000, 2))
    b = a + rng.normal(0, side / 5, a.shape)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    for cutoff in (0.0, 10.0):
        monkeypatch.setattr(geometry, "DENSE_PAIRS", math.inf)
        dense = geometry._broadphase(scene, lo, hi, cutoff)
        monkeypatch.setattr(geometry, "DENSE_PAIRS", 0)
        grid = geometry._broadphase(scene, lo, hi, cutoff)
        for k in (0, 2):  # (item, edge) pairs, then (item, disc) pairs
            item, other = grid[k], grid[k + 1]
            assert np.all(np.diff(item) >= 0)
            order = np.lexsort((other, item))
            np.testing.assert_array_equal(np.c_[item, other][order], np.c_[dense[k], dense[k + 1]])


def test_points_in_obstacles_are_the_zero_distances(scene):
    # The vertices include some lying on another obstacle's edge (obstacles 10 and 11 touch).
    for s in (scene, random_scene(60, 1)):
        pts = np.concatenate([s.edges[0], s.disc_arrays[0], np.random.default_rng(0).uniform(0, s.bounds[2], (3000, 2))])
        point, obstacle = geometry.points_in_obstacles(s, pts)
        expected = np.argwhere(s.obstacle_distances(pts) == 0)
        found = np.c_[point, obstacle]
        assert len(found) > len(s.edges[0])
        np.testing.assert_array_equal(found[np.lexsort(found.T[::-1])], expected)
