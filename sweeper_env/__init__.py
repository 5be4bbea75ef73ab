"""sweeper-env: obstacle avoidance under turning constraints, with an exact analytic planner as yardstick.

Importing the package registers ``sweeper_env/Sweeper-v0`` (every option free, the strict rules by default)
and one id per task with the configuration the shipped agents were trained with (the speed limiter on):
``sweeper_env/SweeperOA-v0``, ``SweeperOB-v0``, ``SweeperOC-v0``, ``SweeperTour-v0``, ``SweeperRandom-v0``, and
``SweeperScenes-v0`` and ``SweeperScenesDense-v0`` (a new seeded scene at every reset), ``SweeperMoving-v0``
(moving obstacles drawn at every reset);
each also makes a native vector env (``gym.make_vec(..., vectorization_mode="vector_entry_point")``).
"""

from gymnasium.envs.registration import register

from sweeper_env.tasks import TASKS, Task

__version__ = "0.4.0"

ENTRY_POINT = "sweeper_env.env.sweeper:SweeperEnv"
#: ``gym.make_vec(id, num_envs=N, vectorization_mode="vector_entry_point")``: N robots in one numpy pass (one
#: SweeperEnv per sub-env under a scene distribution).
VECTOR_ENTRY_POINT = "sweeper_env.env.vector:make_vector_env"

register(id="sweeper_env/Sweeper-v0", entry_point=ENTRY_POINT, vector_entry_point=VECTOR_ENTRY_POINT)


def register_task(task: Task) -> None:
    """Add ``task`` to :data:`sweeper_env.tasks.TASKS` and register its Gymnasium id with the configuration the
    shipped agents train with (the speed limiter on; the route hint too for a random task). The package does
    this for every entry of the list at import."""
    TASKS[task.name] = task
    kwargs = {"task": task.name, "speed_limiter": True}
    if task.random:
        kwargs["route_hint"] = True  # the generalist sees where the shortest route turns next
    # no max_episode_steps: the env truncates at each episode's own time limit, with its summary, whatever
    # the control period (an outer TimeLimit of a fixed count would cut slower-stepped episodes short)
    register(id=task.env_id, entry_point=ENTRY_POINT, vector_entry_point=VECTOR_ENTRY_POINT, kwargs=kwargs)


for _task in list(TASKS.values()):
    register_task(_task)
