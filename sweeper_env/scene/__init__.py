"""The scene: obstacles as plain data, the bounds, the clearance and the robot's limits.

The CUMCM-2012 scene ships as ``data/cumcm2012.json``; users load their own with :func:`load_scene`.
"""

from sweeper_env.scene.model import (
    Circle,
    Polygon,
    Scene,
    SceneError,
    default_scene,
    load_scene,
    scene_from_dict,
)

__all__ = [
    "Circle",
    "Polygon",
    "Scene",
    "SceneError",
    "default_scene",
    "load_scene",
    "scene_from_dict",
]
