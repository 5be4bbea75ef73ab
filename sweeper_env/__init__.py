"""sweeper-env: obstacle avoidance under turning constraints, with an exact analytic planner as yardstick.

Importing the package registers ``sweeper_env/Sweeper-v0`` (every option free, the strict rules by default)
and one id per task with the configuration the shipped agents were trained with (the speed limiter on):
``sweeper_env/SweeperOA-v0``, ``SweeperOB-v0``, ``SweeperOC-v0``, ``SweeperTour-v0``, ``SweeperRandom-v0``;
each also makes a native vector env (``gym.make_vec(..., vectorization_mode="vector_entry_point")``).
"""

from gymnasium.envs.registration import register

from sweeper_env.tasks import TASKS

__version__ = "0.1.0"

ENTRY_POINT = "sweeper_env.env.sweeper:SweeperEnv"
#: ``gym.make_vec(id, num_envs=N, vectorization_mode="vector_entry_point")``: N robots in one numpy pass.
VECTOR_ENTRY_POINT = "sweeper_env.env.vector:SweeperVectorEnv"

register(id="sweeper_env/Sweeper-v0", entry_point=ENTRY_POINT, vector_entry_point=VECTOR_ENTRY_POINT)
for _task in TASKS.values():
    # the generalist sees where the shortest route turns next (route_hint): see docs and SweeperEnv
    _kwargs = {"task": _task.name, "speed_limiter": True, "max_episode_steps": _task.max_episode_steps}
    register(id=_task.env_id, entry_point=ENTRY_POINT, vector_entry_point=VECTOR_ENTRY_POINT,
             kwargs={**_kwargs, "route_hint": True} if _task.random else _kwargs,
             max_episode_steps=_task.max_episode_steps)
