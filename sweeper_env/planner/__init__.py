"""Exact analytic planner: shortest paths with clearance, smooth tours, fastest paths, distance-to-go."""

from sweeper_env.planner.core import Plan, Planner, PlanningError, planner_for
from sweeper_env.pieces import Arc, Line
from sweeper_env.planner.path import Path

__all__ = ["Arc", "Line", "Path", "Plan", "Planner", "PlanningError", "planner_for"]
