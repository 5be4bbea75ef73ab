"""The scene: obstacles as plain data, the bounds, the clearance and the robot's limits.

The CUMCM-2012 scene ships as ``data/cumcm2012.json``; users load their own with :func:`load_scene`, and
:func:`random_scene` makes seeded scenes of any size for scaling runs, :class:`SceneDistribution` a new
scene per episode (the env's ``scene="random"``), and :func:`save_scene` writes any scene as a file.
"""

from sweeper_env.scene.model import Scene, default_scene, load_scene, save_scene, scene_from_dict, scene_to_dict
from sweeper_env.scene.obstacles import (
    OBSTACLE_TYPES,
    Circle,
    Obstacle,
    Polygon,
    SceneError,
    register_obstacle_type,
)
from sweeper_env.scene.generate import (HELD_OUT_SEED, SCENE_DISTRIBUTIONS, SceneDistribution, random_scene,
                                         scene_distribution)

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
    "save_scene",
    "scene_distribution",
    "scene_from_dict",
    "scene_to_dict",
    "HELD_OUT_SEED",
    "SCENE_DISTRIBUTIONS",
    "SceneDistribution",
]
