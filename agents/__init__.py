"""Agents for sweeper-env: the planner-tracking expert, PPO training set-up and evaluation against the optimum."""
