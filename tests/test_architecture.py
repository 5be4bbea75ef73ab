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
    "geometry": {"spatial", "kernels"},
    "scene": {"geometry"},
    "tasks": {"scene"},
    "pieces": {"geometry"},
    "robot": {"scene", "pieces"},
    "planner": {"spatial", "geometry", "scene", "tasks", "pieces", "robot"},
    "world": {"spatial", "kernels", "geometry", "scene", "pieces", "robot"},
    "env": {"spatial", "kernels", "geometry", "scene", "tasks", "pieces", "robot", "planner", "world"},
    "package": {"tasks"},
    "agents": {"geometry", "scene", "tasks", "pieces", "robot", "planner", "world", "env", "package"},
    "train": {"tasks", "env", "agents", "package"},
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
    assert names == {"numpy", "scipy", "gymnasium", "pymunk"}


def test_a_new_obstacle_type_is_one_class(tmp_path):
    """A toy obstacle defined here alone is loaded from a scene file, planned around, and driven into."""
    from dataclasses import dataclass
    from typing import ClassVar

    from independent import assert_legal
    from sweeper_env.env import SweeperEnv
    from sweeper_env.planner import Planner
    from sweeper_env.scene import OBSTACLE_TYPES, Obstacle, load_scene, register_obstacle_type

    @register_obstacle_type
    @dataclass(frozen=True)
    class Diamond(Obstacle):
        """A square standing on a corner: ``center`` (2,) and ``half`` its half diagonal."""

        center: np.ndarray
        half: float
        name: str = "diamond"
        id: object = None
        type_name: ClassVar[str] = "diamond"

        @property
        def corners(self):
            c, h = self.center, self.half
            return np.array([c + (h, 0), c + (0, h), c - (h, 0), c - (0, h)])  # counter-clockwise

        @classmethod
        def from_dict(cls, raw, name, oid, label):
            return cls(np.asarray(raw["center"], float), float(raw["half"]), name=name, id=oid)

        def to_dict(self):
            return {"type": "diamond", "center": self.center.tolist(), "half": self.half}

        def bounding_box(self):
            return self.center - self.half, self.center + self.half

        def edges(self):
            return self.corners, np.roll(self.corners, -1, axis=0)

        def clearance_circles(self, clearance):
            normals = np.array([0.25, 0.75, 1.25, 1.75]) * np.pi  # outward normal of edge k
            return self.corners, np.full(4, clearance), np.roll(normals, 1), np.full(4, np.pi / 2)

        def outline(self, clearance=0.0, n_arc=16):
            return np.vstack([self.corners, self.corners[:1]]) * (1 + clearance / self.half)

        def pymunk_shapes(self, body):
            import pymunk

            return [pymunk.Poly(body, [tuple(v) for v in self.corners])]

        def cache_key(self):
            return ("diamond", tuple(self.center), self.half)

    try:
        file = tmp_path / "diamond.json"
        file.write_text('{"bounds": [0, 0, 300, 300], "points": {"O": [20, 150], "A": [280, 150]},'
                        ' "obstacles": [{"type": "diamond", "center": [150, 150], "half": 60}]}')
        scene = load_scene(file)
        planner = Planner(scene)
        path = planner.fastest(scene.point("O"), scene.point("A"))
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
    finally:
        OBSTACLE_TYPES.pop("diamond", None)


def options_table(text: str) -> list[tuple[str, str]]:
    rows = re.findall(r"^\s*\| `(\w+)` \| (.*?) \|", text, re.M)
    return [(name, default) for name, default in rows]


def test_readme_options_table_is_the_docstrings():
    from sweeper_env.env import SweeperEnv

    doc = inspect.getdoc(SweeperEnv)
    section = doc[doc.index("## Arguments"):doc.index("## Action Space")]
    doc_rows = [line.strip() for line in section.splitlines() if line.strip().startswith("| `")]
    readme = (ROOT / "README.md").read_text()
    readme_rows = [line.strip() for line in readme.splitlines() if line.strip().startswith("| `") and line.count("|") == 4]
    for row in doc_rows:
        assert row in readme_rows, f"README options table lacks or differs on: {row}"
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
