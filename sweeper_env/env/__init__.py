"""The Gymnasium environment: a Pymunk world, a unicycle robot and the planner's optimum as yardstick."""

from sweeper_env.env.episode import NO_VALUE, Cause
from sweeper_env.env.sweeper import SweeperEnv

__all__ = ["SweeperEnv", "Cause", "NO_VALUE"]
