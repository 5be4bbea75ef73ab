"""Regression tests for the second reliability sweep: each case below failed on the main of 2026-12-16."""

import json
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import sweeper_env  # noqa: F401
from sweeper_env.env import SweeperEnv
from sweeper_env.planner import PlanningError, planner_for

ROOT = Path(__file__).resolve().parent.parent


# -- every drawn episode can be won ------------------------------------------------------------------------

@pytest.mark.parametrize("seed", [200, 2198, 3149, 3174, 3605])
def test_the_random_headings_that_had_no_path_are_not_drawn(seed):
    """These seeds drew a heading the planner refuses (-2.254 for seed 200)."""
    env = gym.make("sweeper_env/SweeperRandom-v0")
    env.reset(seed=seed)
    ep = env.unwrapped.episode
    planner_for(ep.scene).shortest(ep.start, ep.goal, ep.heading)  # raises PlanningError if not


def test_every_drawn_heading_has_a_legal_path():
    """1,500 draws (about 130 of them settled by the planner, the others by a whole legal turning circle)."""
    env = SweeperEnv(task="random")
    planner = planner_for(env.scene)
    for seed in range(4000, 5500):
        points, heading, _ = env.draw_episode(seed=seed)
        try:
            planner.shortest(points[0], points[1], heading)
        except PlanningError as exc:
            pytest.fail(f"seed {seed}: drawn heading {heading} has no legal path ({exc})")


def test_an_evaluation_over_those_seeds_writes_its_json(tmp_path):
    out = tmp_path / "out.json"
    done = subprocess.run([sys.executable, "-m", "agents.evaluate", "--agent", "tracker", "--task", "random",
                           "--episodes", "3", "--seed", "198", "--json", str(out)], cwd=ROOT, capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    data = json.loads(out.read_text())
    assert data["episodes"] == 3 and data["success_rate"] == 1.0 and data["no_yardstick"] == 0
