import os

os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
# keep the optimum cache of a test run apart from the user's
os.environ["SWEEPER_ENV_CACHE"] = os.path.join(os.path.dirname(__file__), "..", ".pytest_cache", "sweeper_env_optimum")

import pytest

from sweeper_env.planner import Planner
from sweeper_env.scene import default_scene


@pytest.fixture(scope="session")
def scene():
    return default_scene()


@pytest.fixture(scope="session")
def planner(scene):
    return Planner(scene)
