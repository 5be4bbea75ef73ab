"""sweeper-env: obstacle avoidance under turning constraints, with an exact analytic planner as yardstick.

Importing the package registers ``sweeper_env/Sweeper-v0`` with Gymnasium.
"""

from gymnasium.envs.registration import register

__version__ = "0.1.0"

register(id="sweeper_env/Sweeper-v0", entry_point="sweeper_env.env.sweeper:SweeperEnv")
