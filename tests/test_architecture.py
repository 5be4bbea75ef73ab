"""The architecture's rules, checked on the source: layers import only downward, nobody imports another
module's private names, the env package needs no training stack, a new obstacle type is one class, and the
README's options table is the env docstring's."""

import ast
import inspect
import re
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent

#: Each layer and the layers it may import (docs/architecture.md draws the same picture).
LAYERS = {
    "spatial": set(),
    "kernels": set(),
    "files": set(),
    "geometry": {"spatial", "kernels"},
    "scene": {"geometry"},
    "tasks": {"scene"},
    "pieces": {"geometry"},
    "robot": {"scene", "pieces"},
    "planner": {"spatial", "kernels", "geometry", "scene", "tasks", "pieces", "robot", "files"},
    "world": {"spatial", "kernels", "geometry", "scene", "pieces", "robot"},
    "env": {"spatial", "kernels", "geometry", "scene", "tasks", "pieces", "robot", "planner", "world", "files"},
    "package": {"tasks"},
    "agents": {"geometry", "scene", "tasks", "pieces", "robot", "planner", "world", "env", "package", "files"},
    "train": {"tasks", "env", "agents", "package", "files"},
}
#: Third-party packages a layer must not import (the planner is pure geometry; the env needs no torch).
FORBIDDEN = {
    "planner": {"pymunk", "torch", "stable_baselines3"},
    "geometry": {"pymunk", "torch", "stable_baselines3"},
    "world": {"torch", "stable_baselines3"},
    "env": {"torch", "stable_baselines3"},
    "scene": {"torch", "stable_baselines3"},
}


def layer_of(module: str) -> str | None:
    parts = module.split(".")
    if parts[0] in ("agents", "sweeper_agents"):
        return "agents"
    if parts[0] == "train":
        return "train"
    if parts[0] != "sweeper_env":
        return None
    return parts[1] if len(parts) > 1 else "package"


def sources():
    for path in sorted((ROOT / "sweeper_env").rglob("*.py")) + sorted((ROOT / "agents").rglob("*.py")) + [ROOT / "train.py"]:
        rel = path.relative_to(ROOT).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        yield ".".join(parts), path


def imports(module: str, path: Path):
    """(imported module, imported names) of every import statement, relative ones resolved."""
    tree = ast.parse(path.read_text())
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name, []
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")
                anchor = anchor[: len(anchor) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            folder = ROOT.joinpath(*base.split("."))
            if base.split(".")[0] in ("agents", "sweeper_agents"):
                folder = ROOT.joinpath("agents", *base.split(".")[1:])
            modules = [a.name for a in node.names if (folder / f"{a.name}.py").exists() or (folder / a.name).is_dir()]
            for name in modules:  # `from sweeper_env import geometry` imports the module sweeper_env.geometry
                yield f"{base}.{name}", []
            rest = [a.name for a in node.names if a.name not in modules]
            if rest:
                yield base, rest


def test_layers_import_only_downward_and_no_private_names():
    problems = []
    for module, path in sources():
        own = layer_of(module)
        for target, names in imports(module, path):
            layer = layer_of(target)
            top = target.split(".")[0]
            if top in FORBIDDEN.get(own, set()):
                problems.append(f"{module} imports {target}")
            if layer is None:
                continue
            if layer != own and layer not in LAYERS[own]:
                problems.append(f"{module} ({own}) imports {target} ({layer})")
            other_module = target != module
            private = [n for n in names if n.startswith("_") and not n.startswith("__")]
            if private and other_module:
                problems.append(f"{module} imports private {private} from {target}")
    assert not problems, "\n".join(problems)


def test_no_private_attributes_read_across_modules():
    # `env.unwrapped._state` and friends: nothing outside sweeper_env.env reads the env's private fields
    pattern = re.compile(r"\b(?:env|base|unwrapped|self\.env)\.(_[a-z]\w*)")
    problems = []
    for module, path in sources():
        if layer_of(module) == "env":
            continue
        for lineno, line in enumerate(path.read_text().splitlines(), 1):
            for name in pattern.findall(line):
                problems.append(f"{path.relative_to(ROOT)}:{lineno} reads {name}")
    assert not problems, "\n".join(problems)


def test_env_package_installs_without_the_training_stack():
    text = (ROOT / "pyproject.toml").read_text()
    core = re.search(r"^dependencies = \[(.*?)\]", text, re.S | re.M).group(1)
    names = {re.match(r'\s*"([A-Za-z0-9_-]+)', line).group(1).lower() for line in core.splitlines() if '"' in line}
    assert names == {"numpy", "scipy", "gymnasium", "pymunk", "threadpoolctl"}  # no torch, no SB3


def recipes() -> dict[str, str]:
    """The code blocks of docs/architecture.md's recipes, by name (``<!-- recipe: NAME -->`` before each)."""
    text = (ROOT / "docs" / "architecture.md").read_text()
    return dict(re.findall(r"<!-- recipe: ([\w-]+) -->\n```python\n(.*?)```", text, re.S))


def test_every_extension_point_has_a_recipe():
    assert set(recipes()) == {"task", "obstacle", "observation-part", "reward-term", "agent", "algorithm"}


def _check_task(namespace, tmp_path):
    import gymnasium as gym

    from agents.training import parse_args
    from sweeper_env.env import SweeperEnv

    env = SweeperEnv(task="O-B-O")
    env.reset(seed=0)
    b, o = env.scene.point("B"), env.scene.point("O")
    assert [tuple(t) for t in env.episode.targets] == [tuple(b), tuple(o)]
    made = gym.make("sweeper_env/SweeperOBO-v0")
    assert made.unwrapped.config.task == "O-B-O" and made.unwrapped.config.speed_limiter
    assert parse_args(["--task", "O-B-O"]).task == "O-B-O"


def _undo_task():
    import gymnasium as gym

    from sweeper_env.tasks import TASKS

    TASKS.pop("O-B-O", None)
    gym.registry.pop("sweeper_env/SweeperOBO-v0", None)


def _check_obstacle(namespace, tmp_path):
    """A scene file of the new type loads, the planner goes round it, and the env collides with it."""
    from independent import assert_legal
    from sweeper_env.env import SweeperEnv
    from sweeper_env.planner import Planner
    from sweeper_env.scene import load_scene

    file = tmp_path / "diamond.json"
    file.write_text('{"bounds": [0, 0, 300, 300], "points": {"O": [20, 150], "A": [280, 150]},'
                    ' "obstacles": [{"type": "diamond", "center": [150, 150], "half": 60}]}')
    scene = load_scene(file)
    path = Planner(scene).fastest(scene.point("O"), scene.point("A"))
    assert_legal(scene, path, scene.point("O"), scene.point("A"))  # independent of the Diamond's code
    assert path.length > 260 + 1  # it had to go round
    env = SweeperEnv(scene=scene, start_heading=0.0, optimal_time="shortest")
    env.reset(options={"start": (20, 150), "heading": 0.0})
    for _ in range(200):
        _, _, term, trunc, info = env.step(np.array([0.0, 0.0]))
        if term or trunc:
            break
    # straight at its left corner (90, 150): the step that comes within 10 of it, 60 on, is the last
    assert info["cause"] == "collision"
    assert 60 < info["path_length"] <= 60 + 1.25 + 1e-9


def _undo_obstacle():
    from sweeper_env.scene import OBSTACLE_TYPES

    OBSTACLE_TYPES.pop("diamond", None)


def _check_observation_part(namespace, tmp_path):
    from sweeper_env.env import SweeperEnv
    from sweeper_env.env.vector import SweeperVectorEnv

    env = SweeperEnv(task="O-A")
    assert env.observation_space.shape == (45,)
    obs, info = env.reset(seed=0)
    for _ in range(3):
        obs, _, _, _, info = env.step(np.array([0.5, 0.2]))
    assert obs[-1] == pytest.approx(min(info["clearance"] / 200.0, 1.0), abs=1e-6)
    venv = SweeperVectorEnv(2, task="O-A")
    batch, _ = venv.reset(seed=0)
    assert batch.shape == (2, 45) and np.allclose(batch[:, -1], np.minimum(venv.core.here / 200.0, 1.0), atol=1e-6)


def _undo_observation_part():
    from sweeper_env.env.observation import EXTRA_PARTS

    EXTRA_PARTS[:] = [p for p in EXTRA_PARTS if p.name != "clearance"]


def _check_reward_term(namespace, tmp_path):
    from sweeper_env.env import SweeperEnv
    from sweeper_env.env.vector import SweeperVectorEnv

    env = SweeperEnv(task="O-A")
    env.reset(seed=0)
    _, reward, _, _, info = env.step(np.array([0.5, 0.0]))
    bonus = info["reward_clearance_bonus"]
    assert bonus == pytest.approx(0.01 * min(info["clearance"] - 10.0, 5.0))
    assert reward == pytest.approx(sum(v for k, v in info.items() if k.startswith("reward_")), abs=1e-12)
    venv = SweeperVectorEnv(2, task="O-A")
    venv.reset(seed=0)
    _, rewards, _, _, infos = venv.step(np.array([[0.5, 0.0], [0.5, 0.0]]))
    assert rewards[0] == pytest.approx(reward, abs=1e-12) and "reward_clearance_bonus" in infos


def _undo_reward_term():
    from sweeper_env.env.core import REWARD_TERMS

    REWARD_TERMS[:] = [t for t in REWARD_TERMS if t.name != "clearance_bonus"]


def _check_agent(namespace, tmp_path):
    import json

    from agents.evaluate import main

    out = tmp_path / "straight.json"
    assert main(["--agent", "straight", "--task", "O-A", "--episodes", "1", "--json", str(out)]) == 0
    assert json.loads(out.read_text())["agent"] == "straight"


def _undo_agent():
    from agents.registry import AGENTS

    AGENTS.pop("straight", None)


def _check_algorithm(namespace, tmp_path):
    import json

    from agents.training import main

    conf = tmp_path / "a2c.yml"
    conf.write_text("sweeper_env/SweeperOA-v0:\n  n_timesteps: 64\n  n_envs: 1\n  policy: MlpPolicy\n  n_steps: 32\n")
    out = tmp_path / "run"
    assert main(["--algo", "a2c", "--conf-file", str(conf), "--out", str(out), "--no-progress", "--no-imitation",
                 "--no-tracker", "--eval-episodes", "1", "--eval-freq", "64", "--checkpoint-freq", "64"]) == 0
    assert json.loads((out / "evaluation.json").read_text())["algo"] == "a2c"


def _undo_algorithm():
    from agents.registry import AGENTS, SB3_ALGORITHMS

    AGENTS.pop("a2c", None)
    if "a2c" in SB3_ALGORITHMS:
        SB3_ALGORITHMS.remove("a2c")


@pytest.mark.parametrize("name", ["task", "obstacle", "observation-part", "reward-term", "agent", "algorithm"])
def test_recipes_run(name, tmp_path, monkeypatch):
    """Each recipe of docs/architecture.md, run as written, adds what it says where it says."""
    monkeypatch.chdir(tmp_path)
    check, undo = globals()[f"_check_{name.replace('-', '_')}"], globals()[f"_undo_{name.replace('-', '_')}"]
    namespace: dict = {}
    try:
        exec(compile(recipes()[name], f"docs/architecture.md:{name}", "exec"), namespace)
        check(namespace, tmp_path)
    finally:
        undo()


def options_table(text: str) -> list[tuple[str, str]]:
    rows = re.findall(r"^\s*\| `(\w+)` \| (.*?) \|", text, re.M)
    return [(name, default) for name, default in rows]


def test_the_docs_options_table_is_the_docstrings():
    from sweeper_env.env import SweeperEnv

    doc = inspect.getdoc(SweeperEnv)
    section = doc[doc.index("## Arguments"):doc.index("## Action Space")]
    doc_rows = [line.strip() for line in section.splitlines() if line.strip().startswith("| `")]
    page = (ROOT / "docs" / "environment.md").read_text()
    page_rows = [line.strip() for line in page.splitlines() if line.strip().startswith("| `") and line.count("|") == 4]
    for row in doc_rows:
        assert row in page_rows, f"docs/environment.md's options table lacks or differs on: {row}"
    names = [n for n, _ in options_table(section)]
    params = list(inspect.signature(SweeperEnv.__init__).parameters)[1:]
    assert names == params, "the Arguments section must list every keyword, in order"
    for name, default in options_table(section):
        value = inspect.signature(SweeperEnv.__init__).parameters[name].default
        if default.startswith("`"):
            assert default.strip("`") == repr(value).replace("'", '"'), name


@pytest.mark.parametrize("layout", ["dict"])
def test_flatten_of_the_dict_observation_is_the_flat_one(layout):
    import gymnasium as gym

    import sweeper_env  # noqa: F401

    flat = gym.make("sweeper_env/Sweeper-v0", start_heading=1.2, optimal_time="shortest")
    wrapped = gym.wrappers.FlattenObservation(gym.make("sweeper_env/Sweeper-v0", obs_mode=layout, start_heading=1.2,
                                                       optimal_time="shortest"))
    a, _ = flat.reset(seed=0)
    b, _ = wrapped.reset(seed=0)
    assert np.array_equal(a, b)
    for _ in range(5):
        a = flat.step(np.array([0.2, 0.3]))[0]
        b = wrapped.step(np.array([0.2, 0.3]))[0]
        assert np.array_equal(a, b)
