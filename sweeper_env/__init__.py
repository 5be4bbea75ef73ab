"""sweeper-env: obstacle avoidance under turning constraints, with an exact analytic planner as yardstick."""

__version__ = "0.1.0"
