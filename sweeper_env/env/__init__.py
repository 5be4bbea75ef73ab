"""The Gymnasium environment: a Pymunk world, a unicycle robot and the planner's optimum as yardstick."""

from sweeper_env.env.sweeper import SweeperEnv

__all__ = ["SweeperEnv"]
