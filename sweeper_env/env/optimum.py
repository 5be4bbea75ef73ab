"""The planner's optimum for an episode's start: cached in the process and on disk.

Fastest paths take from under a second (O-A) to a minute and a half (the tour) to optimise, so each answer
is computed once per scene, start, heading and goal, and kept in ``~/.cache/sweeper_env`` (override with
``SWEEPER_ENV_CACHE``; set it to an empty string to keep nothing on disk). The key hashes the scene's data,
so a changed scene never reads a stale answer.
"""

from __future__ import annotations

import hashlib
import json
import os
from functools import lru_cache
from pathlib import Path as FilePath

import numpy as np

from sweeper_env.planner import Planner, planner_for
from sweeper_env.scene import Scene


def _code_key() -> str:
    """Hash of the planner's sources, so that a changed planner never reads an old answer."""
    import sweeper_env.planner as planner_pkg

    folder = FilePath(planner_pkg.__file__).parent
    digest = hashlib.sha256()
    for name in sorted(p.name for p in folder.glob("*.py")):
        digest.update((folder / name).read_bytes())
    return digest.hexdigest()[:12]


def _scene_key(scene: Scene) -> str:
    return hashlib.sha256(repr((_code_key(), scene.cache_key())).encode()).hexdigest()[:16]


def _cache_dir() -> FilePath | None:
    where = os.environ.get("SWEEPER_ENV_CACHE", str(FilePath.home() / ".cache" / "sweeper_env"))
    return FilePath(where) if where else None


def _rounded(points, heading):
    return tuple(tuple(round(float(c), 9) for c in p) for p in points), None if heading is None else round(float(heading), 12)


@lru_cache(maxsize=256)
def _fastest_cached(scene: Scene, points: tuple, heading: float | None) -> dict:
    key = f"{_scene_key(scene)}-{hashlib.sha256(repr((points, heading)).encode()).hexdigest()[:16]}"
    folder = _cache_dir()
    file = folder / f"fastest-{key}.json" if folder else None
    if file is not None and file.exists():
        try:
            return json.loads(file.read_text())
        except (OSError, json.JSONDecodeError):
            pass  # a damaged cache entry is recomputed
    planner: Planner = planner_for(scene)
    pts = [np.array(p) for p in points]
    if len(pts) > 2:
        path = planner.fastest_tour(pts, heading)
    else:
        path = planner.fastest(pts[0], pts[1], heading)
    out = {"time": path.duration(scene.max_speed), "length": path.length, "start_heading": path.start_heading,
           "pieces": path.to_dicts()}
    if file is not None:
        try:
            folder.mkdir(parents=True, exist_ok=True)
            tmp = file.with_suffix(".tmp")
            tmp.write_text(json.dumps(out))
            tmp.replace(file)
        except OSError:
            pass  # read-only home: keep the in-process cache only
    return out


def fastest(scene: Scene, points, heading: float | None) -> dict:
    """{"time", "length", "start_heading", "pieces"} of the fastest path (or tour) through ``points``."""
    pts, h = _rounded(points, heading)
    return _fastest_cached(scene, pts, h)


@lru_cache(maxsize=1024)
def _shortest_cached(scene: Scene, points: tuple, heading: float | None):
    planner = planner_for(scene)
    pts = [np.array(p) for p in points]
    if len(pts) > 2:
        return planner.tour(pts, heading)
    return planner.shortest(pts[0], pts[1], heading)


def shortest(scene: Scene, points, heading: float | None):
    """The shortest path (or smooth tour) through ``points`` from ``heading`` (a :class:`Path`)."""
    pts, h = _rounded(points, heading)
    return _shortest_cached(scene, pts, h)
