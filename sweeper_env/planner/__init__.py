"""Exact analytic planner: shortest paths with clearance, smooth tours, fastest paths, distance-to-go."""
