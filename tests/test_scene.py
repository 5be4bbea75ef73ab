import json

import numpy as np
import pytest

from sweeper_env.scene import Polygon, SceneError, default_scene, load_scene, scene_from_dict


def base():
    return {"bounds": [0, 0, 100, 100], "obstacles": [{"type": "polygon", "vertices": [[10, 10], [30, 10], [30, 30]]}]}


def test_default_scene_has_the_twelve_obstacles_of_the_table(scene):
    assert len(scene.obstacles) == 12
    assert scene.bounds == (0, 0, 800, 800)
    assert scene.clearance == 10 and scene.min_turn_radius == 10 and scene.max_speed == 5
    assert [tuple(scene.point(k)) for k in "OABC"] == [(0, 0), (300, 300), (100, 700), (700, 640)]
    # polygons come out counter-clockwise
    for p in (o for o in scene.obstacles if isinstance(o, Polygon)):
        v = p.vertices
        assert 0.5 * np.sum(v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1]) > 0


@pytest.mark.parametrize(
    "obstacle, message",
    [
        ({"type": "polygon", "vertices": [[10, 10], [30, 10]]}, "at least three vertices"),
        ({"type": "polygon", "vertices": [[10, 10], [50, 10], [30, 20], [50, 50], [10, 50]]}, "not convex"),
        ({"type": "polygon", "vertices": [[10, 10], [50, 50], [50, 10], [10, 50]]}, "not convex"),
        ({"type": "circle", "center": [50, 50], "radius": -3}, "radius must be positive"),
        ({"type": "circle", "center": [95, 50], "radius": 10}, "outside the bounds"),
        ({"type": "polygon", "vertices": [[90, 10], [120, 10], [100, 30]]}, "outside the bounds"),
        ({"type": "hexagon"}, "unknown type"),
        ({"type": "polygon", "vertices": [[10, 10], [20, 10], [30, 10]]}, "collinear"),
    ],
)
def test_bad_obstacles_are_named(obstacle, message):
    data = base()
    data["obstacles"].append({"id": 7, **obstacle})
    with pytest.raises(SceneError, match=message) as info:
        scene_from_dict(data)
    assert "obstacle 7" in str(info.value)


def test_clockwise_polygon_is_accepted_and_reoriented():
    data = base()
    data["obstacles"][0]["vertices"] = [[10, 10], [30, 30], [30, 10]]
    scene = scene_from_dict(data)
    v = scene.obstacles[0].vertices
    e1, e2 = v[1] - v[0], v[2] - v[1]
    assert e1[0] * e2[1] - e1[1] * e2[0] > 0


def test_points_too_close_or_outside_are_refused(scene):
    with pytest.raises(SceneError, match=r"obstacle 5 \(square\)"):
        scene.check_point((75, 100), "goal")
    with pytest.raises(SceneError, match="outside the bounds"):
        scene.check_point((-1, 5), "start")
    with pytest.raises(SceneError, match="finite"):
        scene.check_point((np.nan, 5), "start")
    # exactly at the clearance is legal
    assert scene.check_point((70, 100), "goal")[0] == 70


def test_bad_named_point_in_file_is_refused(tmp_path):
    data = base()
    data["points"] = {"G": [20, 15]}
    f = tmp_path / "s.json"
    f.write_text(json.dumps(data))
    with pytest.raises(SceneError, match="point G"):
        load_scene(f)


def test_malformed_scene_files(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(SceneError, match="not valid JSON"):
        load_scene(bad)
    with pytest.raises(SceneError, match="does not exist"):
        load_scene(tmp_path / "missing.json")
    bad.write_text(json.dumps({"obstacles": [], "colour": "red"}))
    with pytest.raises(SceneError, match="unknown scene keys"):
        load_scene(bad)


def test_shipped_file_round_trips(tmp_path):
    from importlib import resources

    text = resources.files("sweeper_env.scene").joinpath("data/cumcm2012.json").read_text()
    f = tmp_path / "copy.json"
    f.write_text(text)
    assert len(load_scene(f).obstacles) == len(default_scene().obstacles)
