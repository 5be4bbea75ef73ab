"""The planner's optimum for an episode's start: cached in the process and on disk.

A fastest path takes about 10 ms to optimise (a tour about 0.2 s; a first query in a large new scene
longer). Each answer is kept in the process; one that took at least :data:`DISK_MIN_S` to compute is also
kept in ``~/.cache/sweeper_env`` (override with ``SWEEPER_ENV_CACHE``; set it to an empty string to keep
nothing on disk), so the disk holds the slow answers, not one file per random episode. The key hashes the
scene's data and the planner's code, so a changed scene or planner never reads a stale answer. An
optimisation still running after :data:`NOTICE_S` prints one line (and logs it to the ``sweeper_env``
logger), so a slow first reset is never silent.

It is only a cache: an entry is used only if it is a regular file (never a FIFO or a link), carries its
key, query and a signature (an HMAC with the cache folder's own key) that match, and holds a legal path through the query's points whose recomputed
time and length are the stored ones. Anything else is recomputed and rewritten, with a
:class:`CacheWarning` naming the file. Entries are written to a temporary file of their own and renamed
into place, so concurrent writers and readers only ever see whole entries.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import os
import stat
import sys
import tempfile
import threading
import time
import warnings
from collections import OrderedDict
from contextlib import suppress
from functools import lru_cache
from pathlib import Path as FilePath

import numpy as np

from sweeper_env.planner import Planner, planner_for
from sweeper_env.planner.fastest import is_legal
from sweeper_env.planner.path import Path
from sweeper_env.scene import Scene

#: The layout of an entry; one of another format is recomputed.
FORMAT = 2
#: A tour's entry is about 20 kB; a file larger than this is not a cache entry and is not read.
MAX_ENTRY_BYTES = 1 << 20
ENTRY_KEYS = {"format", "key", "query", "checksum", "payload"}
PAYLOAD_KEYS = {"time", "length", "start_heading", "pieces"}
#: An answer that took at least this long (seconds) to compute is written to the disk cache.
DISK_MIN_S = 0.05
#: An optimisation that runs longer than this (seconds) prints a line saying so.
NOTICE_S = 1.0
logger = logging.getLogger("sweeper_env")


class CacheWarning(UserWarning):
    """A cache entry was unusable (it is recomputed) or could not be written (it is kept in this process)."""


class _Invalid(Exception):
    """Why an entry on disk cannot be used."""


#: The package's modules an optimum depends on (the planner, the geometry and kernels it measures with, the
#: scene model, the robot's speed law, this cache's own format): a change to any of them is a new code key.
CODE_MODULES = ("planner/*.py", "kernels/*.py", "scene/*.py", "geometry.py", "pieces.py", "robot.py", "spatial.py",
                "env/optimum.py")


@lru_cache(maxsize=1)
def _code_key() -> str:
    """Hash of the sources of :data:`CODE_MODULES`, so that a changed planner never reads an old answer."""
    root = FilePath(__file__).resolve().parent.parent  # the sweeper_env package
    digest = hashlib.sha256()
    for file in sorted({f for pattern in CODE_MODULES for f in root.glob(pattern)}):
        digest.update(str(file.relative_to(root)).encode() + b"\0" + file.read_bytes())
    return digest.hexdigest()[:12]


def _scene_key(scene: Scene) -> str:
    return hashlib.sha256(repr((_code_key(), scene.cache_key())).encode()).hexdigest()[:16]


def _cache_dir() -> FilePath | None:
    where = os.environ.get("SWEEPER_ENV_CACHE", str(FilePath.home() / ".cache" / "sweeper_env"))
    return FilePath(where) if where else None


def rounded(points, heading):
    """A query's key: its points to 1e-9 and its heading to 1e-12 (Python's correctly rounded ``round``)."""
    return (tuple(tuple(round(c, 9) for c in np.asarray(p, float).tolist()) for p in points),
            None if heading is None else round(float(heading), 12))


def _secret(folder: FilePath) -> bytes:
    """This cache folder's signing key (32 random bytes in ``.key``, made on first use, readable by its owner
    only): entries are signed with it, so an entry that anything but this library wrote or edited, whatever
    checksum it carries, fails its check and is recomputed."""
    file = folder / ".key"
    try:
        return _read_regular(file)
    except FileNotFoundError:
        pass
    folder.mkdir(parents=True, exist_ok=True)
    key = os.urandom(32)
    try:
        fd = os.open(file, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        with os.fdopen(fd, "wb") as out:
            out.write(key)
        return key
    except FileExistsError:  # another process made it first: use theirs
        return _read_regular(file)


def _checksum(key: str, query: dict, payload, secret: bytes = b"") -> str:
    import hmac

    text = json.dumps([key, query, payload], sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hmac.new(secret, text.encode(), hashlib.sha256).hexdigest()


def _read_regular(file: FilePath) -> bytes:
    """The bytes of ``file`` if it is a small regular file; a FIFO, device or link is never opened for reading
    (a FIFO would block forever, a link could point anywhere)."""
    if stat.S_ISLNK(os.lstat(file).st_mode):
        raise _Invalid("a symbolic link, not a regular file")
    flags = os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0)
    fd = os.open(file, flags)  # O_NOFOLLOW also covers a link swapped in since lstat
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise _Invalid("not a regular file")
        if info.st_size > MAX_ENTRY_BYTES:
            raise _Invalid(f"{info.st_size} bytes, larger than any entry")
        chunks = []
        while chunk := os.read(fd, MAX_ENTRY_BYTES + 1):
            chunks.append(chunk)
        return b"".join(chunks)
    finally:
        os.close(fd)


def _check_payload(payload, query: dict, scene: Scene) -> None:
    """Raise :class:`_Invalid` unless ``payload`` is a legal path through the query with its own time.

    Comparisons are written so that NaN fails them.
    """
    if not isinstance(payload, dict) or set(payload) != PAYLOAD_KEYS:
        raise _Invalid("the payload is not {time, length, start_heading, pieces}")
    try:
        path = Path.from_dicts(payload["pieces"])
        stored = {k: float(payload[k]) for k in ("time", "length", "start_heading")}
    except (KeyError, TypeError, ValueError, IndexError, AttributeError) as exc:
        raise _Invalid(f"unreadable pieces ({type(exc).__name__}: {exc})") from None
    points, heading = np.array(query["points"], float), query["heading"]
    if not path.pieces or not is_legal(scene, path, heading, waypoints=points[1:-1]):
        raise _Invalid("the stored path breaks the rules or misses a waypoint")
    if not (np.hypot(*(path.start - points[0])) <= 1e-6 and np.hypot(*(path.end - points[-1])) <= 1e-6):
        raise _Invalid("the stored path does not join the query's start and goal")
    for name, actual in (("time", path.duration(scene.max_speed)), ("length", path.length)):
        if not (math.isfinite(stored[name]) and math.isclose(stored[name], actual, rel_tol=1e-9, abs_tol=1e-9)):
            raise _Invalid(f"the stored {name} {stored[name]!r} is not its path's {actual!r}")
    if not abs(math.remainder(stored["start_heading"] - path.start_heading, 2 * math.pi)) <= 1e-9:
        raise _Invalid(f"the stored start heading {stored['start_heading']!r} is not its path's")


def _load(file: FilePath, key: str, query: dict, scene: Scene) -> dict | None:
    """The payload of the entry at ``file``; None if there is none, or it is unusable (with a warning)."""
    try:
        entry = json.loads(_read_regular(file).decode("utf-8"))
        if not isinstance(entry, dict) or set(entry) != ENTRY_KEYS:
            raise _Invalid(f"not a cache entry (expected the keys {sorted(ENTRY_KEYS)})")
        if entry["format"] != FORMAT:
            raise _Invalid(f"format {entry['format']!r}, this version writes {FORMAT}")
        if entry["key"] != key or entry["query"] != query:
            raise _Invalid("the entry is another query's")
        if entry["checksum"] != _checksum(key, query, entry["payload"], _secret(file.parent)):
            raise _Invalid("the signature does not match the payload (written or edited by something else)")
        _check_payload(entry["payload"], query, scene)
        return entry["payload"]
    except FileNotFoundError:
        return None
    except RecursionError:  # a document nested deeper than the parser goes (no entry is)
        warnings.warn(f"sweeper_env cache: {file} is unusable (nested too deep to be an entry); recomputing it",
                      CacheWarning, stacklevel=4)
        return None
    except (_Invalid, OSError, UnicodeDecodeError, ValueError) as exc:  # JSONDecodeError is a ValueError
        warnings.warn(f"sweeper_env cache: {file} is unusable ({exc}); recomputing it", CacheWarning, stacklevel=4)
        return None


#: Cache folders already warned about as unwritable (one warning each, not one per entry).
_unwritable: set[str] = set()


def _store(file: FilePath, key: str, query: dict, payload: dict) -> None:
    """Write an entry atomically: a temporary file of this writer's own, then a rename over ``file``."""
    try:
        entry = {"format": FORMAT, "key": key, "query": query,
                 "checksum": _checksum(key, query, payload, _secret(file.parent)), "payload": payload}
        fd, tmp = tempfile.mkstemp(dir=file.parent, prefix=f".{file.name}.", suffix=".tmp")
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as out:
                json.dump(entry, out)
            os.replace(tmp, file)
        except BaseException:
            with suppress(OSError):
                os.unlink(tmp)
            raise
    except OSError as exc:
        if str(file.parent) not in _unwritable:
            _unwritable.add(str(file.parent))
            warnings.warn(f"sweeper_env cache: cannot write {file} ({exc}); keeping answers in this process only",
                          CacheWarning, stacklevel=4)


def _key(scene: Scene, points: tuple, heading: float | None) -> str:
    return f"{_scene_key(scene)}-{hashlib.sha256(repr((points, heading)).encode()).hexdigest()[:16]}"


#: The answers of this process, most recent last (at most _MEMORY_SIZE).
_memory: "OrderedDict[tuple, dict]" = OrderedDict()
_MEMORY_SIZE = 256


def _keep(memory: OrderedDict, key: tuple, answer) -> None:
    """Put ``answer`` in one of this process's memos, forgetting the oldest beyond its size."""
    memory[key] = answer
    while len(memory) > (_MEMORY_SIZE if memory is _memory else _SHORTEST_MEMORY_SIZE):
        memory.popitem(last=False)


def _fastest_cached(scene: Scene, points: tuple, heading: float | None) -> dict:
    mkey = (scene, points, heading)
    payload = _memory.get(mkey)
    if payload is None:
        payload = _fastest_computed(scene, points, heading)
        _keep(_memory, mkey, payload)
    else:
        _memory.move_to_end(mkey)
    return payload


_fastest_cached.cache_clear = _memory.clear  # as functools' caches have it (tests start from an empty one)


def fastest_known(scene: Scene, points: tuple, heading: float | None) -> bool:
    """Whether this process already holds the fastest path of a :func:`rounded` query (nothing to wait for)."""
    return (scene, points, heading) in _memory


def _fastest_computed(scene: Scene, points: tuple, heading: float | None) -> dict:
    key = _key(scene, points, heading)
    query = {"points": [list(p) for p in points], "heading": heading}
    folder = _cache_dir()
    file = folder / f"fastest-{key}.json" if folder else None
    if file is not None and (payload := _load(file, key, query, scene)) is not None:
        return payload
    what = f"{'tour' if len(points) > 2 else 'path'} through {[tuple(round(c, 1) for c in p) for p in points]}"
    what += "" if heading is None else f" from heading {heading:.3f} rad"
    with _notice(f"sweeper_env: optimising the fastest {what}; it is not cached yet and takes more than "
                 f"{NOTICE_S:g} s"):
        planner: Planner = planner_for(scene)
        # the optimisation alone decides whether the answer goes to disk: a drawn scene's first query also
        # builds its planner, which is no reason to keep one file per episode of a scene distribution
        started = time.perf_counter()
        pts = [np.array(p) for p in points]
        if len(pts) > 2:
            path = planner.fastest_tour(pts, heading)
        else:
            path = planner.fastest(pts[0], pts[1], heading)
    payload = {"time": path.duration(scene.max_speed), "length": path.length, "start_heading": path.start_heading,
               "pieces": path.to_dicts()}
    if file is not None and time.perf_counter() - started >= DISK_MIN_S:
        _store(file, key, query, payload)
    return payload


class _notice:
    """A context that prints (and logs) ``line`` once if it is still running after :data:`NOTICE_S`: from a
    timer while it runs, or at its end if the timer thread had no turn yet."""

    def __init__(self, line: str):
        self.line = line
        self._lock = threading.Lock()
        self._said = False

    def _say(self) -> None:
        with self._lock:
            if self._said:
                return
            self._said = True
        print(self.line, file=sys.stderr, flush=True)
        logger.info(self.line)

    def __enter__(self) -> "_notice":
        self._start = time.perf_counter()
        self._timer = None
        if math.isfinite(NOTICE_S):  # infinite: no notice at all (the yardstick worker), and no thread
            self._timer = threading.Timer(NOTICE_S, self._say)
            self._timer.daemon = True
            self._timer.start()
        return self

    def __exit__(self, *exc) -> None:
        if self._timer is not None:
            self._timer.cancel()
        if time.perf_counter() - self._start >= NOTICE_S:
            self._say()


def fastest(scene: Scene, points, heading: float | None, margin: float = 0.0) -> dict:
    """{"time", "length", "start_heading", "pieces"} of the fastest path (or tour) through ``points``; with
    ``margin`` > 0, one that keeps that much more than the scene's clearance (a SceneError where a point
    lies within the wider margin, a PlanningError where no such path exists)."""
    pts, h = rounded(points, heading)
    return _fastest_cached(widened(scene, margin) if margin else scene, pts, h)


@lru_cache(maxsize=32)
def widened(scene: Scene, margin: float) -> Scene:
    """``scene`` with ``margin`` more clearance (one object per scene and margin, so caches keep finding it)."""
    import dataclasses

    return dataclasses.replace(scene, clearance=scene.clearance + float(margin))


#: The shortest paths of this process, most recent last (at most _SHORTEST_MEMORY_SIZE).
_shortest_memory: "OrderedDict[tuple, object]" = OrderedDict()
_SHORTEST_MEMORY_SIZE = 4 * _MEMORY_SIZE


def _shortest_cached(scene: Scene, points: tuple, heading: float | None):
    mkey = (scene, points, heading)
    path = _shortest_memory.get(mkey)
    if path is None:
        planner = planner_for(scene)
        pts = [np.array(p) for p in points]
        path = planner.tour(pts, heading) if len(pts) > 2 else planner.shortest(pts[0], pts[1], heading)
        _keep(_shortest_memory, mkey, path)
    else:
        _shortest_memory.move_to_end(mkey)
    return path


def shortest(scene: Scene, points, heading: float | None):
    """The shortest path (or smooth tour) through ``points`` from ``heading`` (a :class:`Path`)."""
    pts, h = rounded(points, heading)
    return _shortest_cached(scene, pts, h)


def shortest_known(scene: Scene, points: tuple, heading: float | None) -> bool:
    """Whether this process already holds the shortest path of a :func:`rounded` query."""
    return (scene, points, heading) in _shortest_memory


def remember(kind: str, scene: Scene, points: tuple, heading: float | None, answer) -> None:
    """Keep another process's answer to a :func:`rounded` query (the yardstick worker's: the planner's own), so
    that this process asks no more: ``kind`` "fastest" (a payload) or "shortest" (a path)."""
    _keep(_memory if kind == "fastest" else _shortest_memory, (scene, points, heading), answer)
