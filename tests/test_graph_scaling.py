"""The culled tangent-graph build against the all-pairs build it replaces, on seeded random scenes.

The reference lists every pair of live circles in all four direction combinations, as the build did before
culling, and checks each exactly with the dense broad phase: no cone prefilter, no occlusion raster, no grid.
"""

import dataclasses
import math

import numpy as np
import pytest

from sweeper_env import geometry
from sweeper_env.planner import graph as graph_module
from sweeper_env.planner.graph import TangentGraph, point_terminal, pose_terminal
from sweeper_env.scene import default_scene
from sweeper_env.scene.generate import random_scene

# (obstacles, seed, clearance): a clearance of 0.5 makes the raster's cells wider than it, so only cells
# deep inside obstacles are marked.
SCENES = [(30, 1, 10.0), (40, 2, 10.0), (50, 3, 10.0), (60, 4, 10.0), (60, 5, 10.0), (40, 6, 0.5)]


class AllPairs(TangentGraph):
    """The build before culling: buried vertices found densely, then all pairs x 4 direction combinations."""

    def _alive(self):
        d = self.scene.obstacle_distances(self.centers)
        d[np.arange(len(self.radii)), self.owner] = np.inf
        return d.min(axis=1) > 0

    def _candidates(self, ids):
        i, j = np.meshgrid(ids, ids, indexing="ij")
        off = i != j
        i, j = i[off], j[off]
        return (np.tile(i, 4), np.repeat([1.0, 1.0, -1.0, -1.0], len(i)),
                np.tile(j, 4), np.repeat([1.0, -1.0, 1.0, -1.0], len(i)))


def reference(scene, monkeypatch) -> AllPairs:
    with monkeypatch.context() as m:
        m.setattr(graph_module, "raster_for", lambda scene: None)
        m.setattr(geometry, "DENSE_PAIRS", math.inf)
        return AllPairs(scene)


def edge_table(graph: TangentGraph) -> tuple[np.ndarray, np.ndarray]:
    """Static edges keyed by (from circle, direction, to circle, direction), in key order, with their length,
    end points and whether the chain arc leaving each end is legal."""
    circle, _, direction, point = graph.static_nodes
    frm, to, length = graph.static_segments
    keys = np.c_[circle[frm], direction[frm], circle[to], direction[to]]
    values = np.c_[length, point[frm], point[to], graph.static_arc_ok[frm], graph.static_arc_ok[to]]
    order = np.lexsort(keys.T[::-1])
    return keys[order], values[order]


def legal_points(scene, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    pts = rng.uniform(scene.bounds[:2], scene.bounds[2:], (20 * n, 2))
    return pts[scene.clearance_at(pts) >= scene.clearance][:n]


@pytest.mark.parametrize("n, seed, clearance", [(0, 0, 10.0)] + SCENES)
def test_culled_build_equals_all_pairs(monkeypatch, n, seed, clearance):
    scene = default_scene() if n == 0 else dataclasses.replace(random_scene(n, seed), clearance=clearance)
    graph, ref = TangentGraph(scene), reference(scene, monkeypatch)
    assert (graph.raster is not None) == (n > 0)
    keys, values = edge_table(graph)
    ref_keys, ref_values = edge_table(ref)
    assert len(keys) > 10 * len(scene.obstacles)  # a real graph, not two empty ones
    np.testing.assert_array_equal(keys, ref_keys)
    np.testing.assert_allclose(values, ref_values, rtol=0, atol=1e-9)

    pts = legal_points(scene, 12, seed)
    radius = scene.min_turn_radius
    for k, (a, b) in enumerate(zip(pts[::2], pts[1::2])):
        start = point_terminal(a) if k % 2 else pose_terminal(a, k, radius)
        length, path = graph.shortest(start, point_terminal(b))
        ref_length, _ = ref.shortest(start, point_terminal(b))
        assert length == pytest.approx(ref_length, abs=1e-9)
        assert np.isfinite(length) == (path is not None)


def test_raster_marks_only_what_the_exact_check_rejects():
    scene = random_scene(60, 4)
    raster = TangentGraph(scene).raster
    cx, cy = np.nonzero(raster.blocked_cells)
    corners = raster.origin + raster.cell * (np.c_[cx, cy][:, None] + [[0, 0], [0, 1], [1, 0], [1, 1], [0.5, 0.5]])
    assert np.all(scene.clearance_at(corners.reshape(-1, 2)) < scene.clearance - 1e-6)
    rng = np.random.default_rng(0)
    a = rng.uniform(scene.bounds[:2], scene.bounds[2:], (3000, 2))
    b = np.clip(a + rng.normal(0, 300, a.shape), scene.bounds[:2], scene.bounds[2:])
    blocked = raster.blocked(a, b)
    assert 0.2 < blocked.mean() < 0.95
    exact = geometry.segments_to_obstacles(scene, a[blocked], b[blocked]).min(axis=1)
    assert np.all(exact < scene.clearance - 1e-6)
