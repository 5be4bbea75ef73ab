"""The task registry: every task id, what it asks of the robot, and the Gymnasium id registered for it.

A task is either a fixed sequence of the scene's named points (``"O-A"``: from O to A; ``"O-A-B-C-O"``: the
tour, waypoints in order) or random (start, heading and goal drawn at every reset: ``"random"`` on the CUMCM-2012 scene, ``"scenes"``
and ``"scenes-dense"`` on a new seeded scene at every reset as well, ``"moving"`` among moving obstacles drawn at
every reset). This is the one
list of tasks; the planner's table, the environment, train.py and the evaluation all read it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sweeper_env.scene import Scene, SceneError


@dataclass(frozen=True)
class Task:
    """One task: its id, the scene points it visits (none for ``random``) and its registered env id.

    The registered ids carry no step cap of their own: every episode truncates at its own time limit
    (``time_limit_factor`` x d0 / 5 plus a U-turn, in seconds), whatever the control period, so no outer
    ``TimeLimit`` can come first and cut an episode without its summary.
    """

    name: str
    points: tuple[str, ...]
    env_id: str
    #: the scene distribution its episodes draw their scenes from (``"random"``: a new map every episode);
    #: None: the env's ``scene`` (the CUMCM-2012 scene by default)
    scene: str | None = None
    #: its moving obstacles (``"random"``: drawn at every reset, the env's ``movers``); None: none
    movers: str | None = None

    @property
    def random(self) -> bool:
        return not self.points


TASKS: dict[str, Task] = {
    t.name: t
    for t in (
        Task("O-A", ("O", "A"), "sweeper_env/SweeperOA-v0"),
        Task("O-B", ("O", "B"), "sweeper_env/SweeperOB-v0"),
        Task("O-C", ("O", "C"), "sweeper_env/SweeperOC-v0"),
        Task("O-A-B-C-O", ("O", "A", "B", "C", "O"), "sweeper_env/SweeperTour-v0"),
        Task("random", (), "sweeper_env/SweeperRandom-v0"),
        Task("scenes", (), "sweeper_env/SweeperScenes-v0", scene="random"),
        Task("scenes-dense", (), "sweeper_env/SweeperScenesDense-v0", scene="random-dense"),
        Task("moving", (), "sweeper_env/SweeperMoving-v0", movers="random"),
    )
}
#: The paper's four tasks (fixed points), in the order the tables print them.
PAPER_TASKS: tuple[str, ...] = tuple(name for name, t in TASKS.items() if not t.random)


def get_task(name: str) -> Task:
    """The task called ``name``; an unknown id is refused with the known ones listed."""
    try:
        return TASKS[name]
    except KeyError:
        raise ValueError(f"unknown task {name!r}; choose one of {list(TASKS)}") from None


def task_points(scene: Scene, name: str) -> list[np.ndarray]:
    """The points of a task id such as ``"O-A"``, or of any dash-joined names of the scene's points."""
    names = get_task(name).points if name in TASKS else tuple(name.split("-"))
    if len(names) < 2:
        raise SceneError(f"task {name!r} must name at least two points, like 'O-A'")
    return [scene.point(n) for n in names]
