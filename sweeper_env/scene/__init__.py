"""The scene: obstacles as plain data, the bounds, the clearance and the robot's limits.

The CUMCM-2012 scene ships as ``data/cumcm2012.json``; users load their own with :func:`load_scene`, and
:func:`random_scene` makes seeded scenes of any size for scaling runs.
"""

from sweeper_env.scene.model import Scene, default_scene, load_scene, scene_from_dict
from sweeper_env.scene.obstacles import (
    OBSTACLE_TYPES,
    Circle,
    Obstacle,
    Polygon,
    SceneError,
    register_obstacle_type,
)
from sweeper_env.scene.generate import random_scene

__all__ = [
    "OBSTACLE_TYPES",
    "Obstacle",
    "register_obstacle_type",
    "Circle",
    "Polygon",
    "Scene",
    "SceneError",
    "default_scene",
    "load_scene",
    "random_scene",
    "scene_from_dict",
]
