"""Write one page per registered id into ``docs/envs/``, in the format of Gymnasium's environment pages, from
the env's docstring and the ids' registrations: ``python docs/make_env_pages.py``. ``tests/test_docs.py``
checks that the committed pages are what this writes."""

from __future__ import annotations

import inspect
import re
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

SECTIONS = ("Description", "Action Space", "Observation Space", "Rewards", "Starting State", "Episode End", "Info",
            "Arguments", "Version History")
#: What each task id asks, in a sentence.
ABOUT = {
    "Sweeper-v0": "Every option free, the strict rules by default (no speed limiter): the id to build your own "
                  "configuration on.",
    "O-A": "From O (0, 0) to A (300, 300), the paper's first task: one corner to round.",
    "O-B": "From O to B (100, 700): five corners.",
    "O-C": "From O to C (700, 640): the longest single leg.",
    "O-A-B-C-O": "The tour: A, B and C in order and back to O, tangent-continuous through every waypoint.",
    "random": "A random legal start, heading and goal at every reset: the generalist's task, with the route hint.",
    "scenes": "A new seeded scene at every reset (10-14 obstacles at the CUMCM scene's density, passages at least 10 "
              "wide), with a random legal start, heading and goal on it, and the route hint: the scene generalist's task.",
    "scenes-dense": "As SweeperScenes-v0 on denser scenes: 20-26 smaller obstacles, passages down to 2 units wide.",
    "moving": "The CUMCM scene with three moving obstacles drawn at every reset (discs and convex polygons on segments, "
              "circles and closed polylines), a random legal start, heading and goal, and the route hint; the info "
              "gives the static optimum (a lower bound) and the baseline planner's time.",
}


def sections(doc: str) -> dict[str, str]:
    parts = re.split(r"^## (.+)$", doc, flags=re.M)
    return {name.strip(): body.strip() for name, body in zip(parts[1::2], parts[2::2])}


def page(env_id: str, kwargs: dict, doc: dict[str, str]) -> str:
    import gymnasium as gym

    env = gym.make(env_id)
    base = env.unwrapped
    task = kwargs.get("task", "O-A")
    fixed = ", ".join(f"`{k}={v!r}`" for k, v in kwargs.items()) or "none"
    lines = [
        f"# {env_id}", "",
        ABOUT["Sweeper-v0" if env_id.endswith("/Sweeper-v0") else task], "",
        "| | |", "|---|---|",
        f"| id | `{env_id}` |",
        f"| options it fixes | {fixed} |",
        f"| action space | `{env.action_space}` |",
        f"| observation space | `Box({base.observation_space.shape[0]},)` float32, entries in [-1, 1] |",
        f"| vector env | `gym.make_vec(\"{env_id}\", num_envs=N, vectorization_mode=\"vector_entry_point\")` |",
        f"| import | `import sweeper_env` (or `gym.make(\"sweeper_env:{env_id}\")`) |", "",
        "```python",
        "import gymnasium as gym",
        "import sweeper_env",
        "",
        f'env = gym.make("{env_id}")',
        "obs, info = env.reset(seed=0)",
        "obs, reward, terminated, truncated, info = env.step(env.action_space.sample())",
        "```", "",
    ]
    env.close()
    for name in SECTIONS:
        body = doc[name]
        if name == "Arguments" and kwargs:
            body = f"This id passes {fixed}; any option below can be given to `gym.make` as well.\n\n" + body
        lines += [f"## {name}", "", body, ""]
    return "\n".join(lines).rstrip() + "\n"


def main(out: Path = HERE / "envs") -> list[Path]:
    import gymnasium as gym

    import sweeper_env
    from sweeper_env.env import SweeperEnv
    from sweeper_env.tasks import TASKS

    doc = sections(inspect.getdoc(SweeperEnv))
    out.mkdir(parents=True, exist_ok=True)
    ids = ["sweeper_env/Sweeper-v0"] + [t.env_id for t in TASKS.values()]
    written = []
    for env_id in ids:
        file = out / f"{env_id.split('/')[1]}.md"
        file.write_text(page(env_id, dict(gym.spec(env_id).kwargs), doc))
        written.append(file)
    rows = [f"| [`{i}`]({i.split('/')[1]}.md) | "
            f"{ABOUT['Sweeper-v0' if i.endswith('/Sweeper-v0') else gym.spec(i).kwargs['task']]} |" for i in ids]
    index = ["# Environments", "",
             f"`import sweeper_env` registers these ids (sweeper-env {sweeper_env.__version__}). The task ids carry the "
             "configuration the shipped agents were trained with, so a trainer that knows only an id gets a "
             "trainable env.", "", "| id | task |", "|---|---|", *rows, ""]
    (out / "index.md").write_text("\n".join(index))
    return written + [out / "index.md"]


if __name__ == "__main__":
    for f in main():
        print(f"wrote {f}")
