"""The episodes' yardsticks computed beside the env: from each episode's reset on, a worker process plans its
shortest path (the length ratio's yardstick, a few milliseconds) and then optimises its fastest path, so an
episode that ends in success finds both ready, or nearly.

A fastest path takes 10-30 ms to optimise (a median of 18 ms over 200 random queries on a 2-core machine); a
policy that succeeds reaches the goal in a few hundred steps of a few hundred microseconds each, so computing
the yardstick at the end cost it 30-50 % of its env time.
The worker is a plain ``python -m sweeper_env.env.yardstick`` child (never a re-import of the user's main
module, as multiprocessing's spawn would do), started on the first request and fed through its pipes. The
answer is the planner's own, so it equals what the env would compute in-process (``tests/test_yardstick.py``).

At an episode's end the env takes the worker's answer if it is there, waits for it if the worker is on it,
and otherwise computes it in-process (telling the worker to drop it): it never waits for work that has not
started. A failed episode withdraws its request. No worker is started inside a daemonic process (the
sub-processes of Gymnasium's ``AsyncVectorEnv`` and Stable-Baselines3's ``SubprocVecEnv``), with
``SWEEPER_ENV_YARDSTICK_WORKER=0``, or where starting one fails: the env then computes as before.
"""

from __future__ import annotations

import math
import os
import pickle
import queue
import struct
import subprocess
import sys
import threading
from collections import OrderedDict
from pathlib import Path

#: Requests waiting or running in the worker beyond which new ones are not sent (computed in-process if
#: needed): a vector env of thousands of robots ends more episodes than one worker can optimise. Eight
#: episodes' worth: each asks for its shortest path (milliseconds) and its fastest.
MAX_PENDING = 16
#: What a request asks for: the fastest path's payload (``optimum.fastest``), or the shortest path itself
#: (``optimum.shortest``, the yardstick of the length ratio and of ``optimal_time="shortest"``).
KINDS = ("fastest", "shortest")
#: Scenes the worker keeps (sent once each, then named by a key; pickling a scene costs more than an episode's
#: reset): the oldest is forgotten beyond this many, as a scene distribution draws a new one every episode.
MAX_SCENES = 32
_HEADER = struct.Struct("!I")


def _send(stream, message) -> None:
    data = pickle.dumps(message, protocol=pickle.HIGHEST_PROTOCOL)
    stream.write(_HEADER.pack(len(data)) + data)
    stream.flush()


def _receive(stream):
    head = stream.read(_HEADER.size)
    if len(head) < _HEADER.size:
        raise EOFError
    (size,) = _HEADER.unpack(head)
    return pickle.loads(stream.read(size))


class Worker:
    """The main process's side: requests by id, answers collected by a reader thread."""

    def __init__(self):
        root = str(Path(__file__).resolve().parents[2])  # where sweeper_env is imported from
        env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [root, os.environ.get("PYTHONPATH")]))}
        self._proc = subprocess.Popen([sys.executable, "-m", "sweeper_env.env.yardstick"], stdin=subprocess.PIPE,
                                      stdout=subprocess.PIPE, env=env)
        self._lock = threading.Condition()
        self._started: set[int] = set()
        self._done: dict[int, tuple[bool, object]] = {}
        self._pending: set[int] = set()
        self._next = 0
        self._scenes: OrderedDict = OrderedDict()  # scene -> its key in the worker, oldest first
        self.alive = True
        # requests go out through a writer thread: a reset never waits on the pipe (a worker still starting,
        # or busy with a drawn scene's first query, reads it late)
        self._outbox: queue.SimpleQueue = queue.SimpleQueue()
        threading.Thread(target=self._read, name="sweeper-yardstick", daemon=True).start()
        self._writer = threading.Thread(target=self._write, name="sweeper-yardstick-out", daemon=True)
        self._writer.start()

    def _write(self) -> None:
        while (message := self._outbox.get()) is not None:
            try:
                _send(self._proc.stdin, message)
            except (OSError, ValueError):
                with self._lock:
                    self.alive = False
                    self._pending.clear()
                    self._lock.notify_all()
                return
        try:
            self._proc.stdin.close()
        except OSError:
            pass

    def _read(self) -> None:
        try:
            while True:
                kind, rid, value = _receive(self._proc.stdout)
                with self._lock:
                    if kind == "started":
                        self._started.add(rid)
                    else:
                        self._started.discard(rid)
                        if rid in self._pending:  # still wanted (a withdrawn one's answer is dropped)
                            self._pending.discard(rid)
                            self._done[rid] = (kind == "done", value)
                    self._lock.notify_all()
        except (EOFError, OSError, pickle.UnpicklingError):
            with self._lock:
                self.alive = False
                self._lock.notify_all()

    def submit(self, scene, points, heading, kind: str = "fastest") -> int | None:
        """Send a request for the ``kind`` of path (:data:`KINDS`); its id, or None when the worker is gone or busy
        with enough already."""
        with self._lock:
            if not self.alive or len(self._pending) >= MAX_PENDING:
                return None
            rid = self._next
            self._next += 1
            self._pending.add(rid)
            key = self._scenes.get(scene)
            if key is None:  # the scene goes once (in order, ahead of the requests naming it)
                key = self._scenes[scene] = rid
                self._outbox.put(("scene", key, scene))
                if len(self._scenes) > MAX_SCENES:
                    self._outbox.put(("forget", self._scenes.popitem(last=False)[1], None))
            else:
                self._scenes.move_to_end(scene)
        self._outbox.put((kind, rid, (key, points, heading)))
        return rid

    def take(self, rid: int, queued: bool = False):
        """(True, answer) if the worker has answered ``rid`` or is working on it (waited for), (False, None)
        if it has not started it (it is withdrawn: compute it yourself), unless ``queued``: then that is
        waited for too. An answer may be an exception (:class:`_Raised`)."""
        with self._lock:
            while rid in self._pending and (queued or rid in self._started) and self.alive:
                self._lock.wait()
            if rid in self._done:
                ok, value = self._done.pop(rid)
                return True, (value if ok else _Raised(value))
        self.withdraw(rid)
        return False, None

    def withdraw(self, rid: int) -> None:
        """The answer to ``rid`` is no longer wanted."""
        with self._lock:
            self._pending.discard(rid)
            self._done.pop(rid, None)
            alive = self.alive
        if alive:
            self._outbox.put(("withdraw", rid, None))

    def close(self) -> None:
        """Close the worker's input once the requests already queued are out (a second at most): it then ends,
        before this process does (a worker left reading a pipe that closes only at this process's exit dies
        noisily)."""
        self._outbox.put(None)
        self._writer.join(timeout=1.0)
        try:
            self._proc.stdin.close()
        except (OSError, ValueError):
            pass


class _Raised:
    """An exception the worker's planner raised (a PlanningError, say), to raise in the caller."""

    def __init__(self, exc: BaseException):
        self.exc = exc


_worker: Worker | None = None
_worker_failed = False


def worker() -> Worker | None:
    """This process's worker, started on first use; None where none may or can run."""
    global _worker, _worker_failed
    if _worker is not None and _worker.alive:
        return _worker
    if _worker_failed or os.environ.get("SWEEPER_ENV_YARDSTICK_WORKER", "1") == "0":
        return None
    import multiprocessing

    if multiprocessing.current_process().daemon:
        return None  # a vector env's sub-process: one worker per such process would crowd the machine
    try:
        _worker = Worker()
    except OSError:
        _worker_failed = True
        return None
    import atexit

    atexit.register(_worker.close)
    return _worker


class Prefetch:
    """One episode's request: :meth:`result` gives the answer (the worker's, or None to compute it here)."""

    def __init__(self, scene, points, heading, kind: str = "fastest"):
        self._worker = worker()
        self._rid = self._worker.submit(scene, points, heading, kind) if self._worker is not None else None

    def result(self):
        """The worker's answer (a payload dict), or None if it has none: compute it in-process then."""
        if self._rid is None:
            return None
        rid, self._rid = self._rid, None
        ok, value = self._worker.take(rid)
        if isinstance(value, _Raised):
            raise value.exc
        return value if ok else None

    def withdraw(self) -> None:
        if self._rid is not None:
            self._worker.withdraw(self._rid)
            self._rid = None


def serve(stdin=None, stdout=None) -> None:
    """The worker's loop: answer requests in order, skipping withdrawn ones, until stdin closes."""
    from collections import deque

    from sweeper_env.env import optimum

    stdin, stdout = stdin or sys.stdin.buffer, stdout or sys.stdout.buffer
    queue: deque = deque()
    withdrawn: set[int] = set()
    scenes: dict = {}  # key -> scene, as the requests name them
    lock = threading.Condition()
    closed = []

    def read() -> None:
        try:
            while True:
                kind, rid, args = _receive(stdin)
                with lock:
                    if kind == "withdraw":
                        withdrawn.add(rid)
                    elif kind == "scene":
                        scenes[rid] = args
                    else:  # a request, or a scene to forget once the requests before it are done
                        queue.append((kind, rid, args))
                    lock.notify()
        except (EOFError, OSError):
            with lock:
                closed.append(True)
                lock.notify()

    threading.Thread(target=read, daemon=True).start()
    while True:
        with lock:
            while not queue and not closed:
                lock.wait()
            if not queue:
                return
            kind, rid, args = queue.popleft()
            if kind == "forget":
                scenes.pop(rid, None)
                continue
            if rid in withdrawn:
                withdrawn.discard(rid)
                continue
        try:
            _send(stdout, ("started", rid, None))
            try:
                key, points, heading = args
                answer = ("done", rid, (optimum.fastest if kind == "fastest" else optimum.shortest)(scenes[key], points, heading))
            except Exception as exc:  # the planner's refusal travels back as the exception it is
                answer = ("failed", rid, exc)
            _send(stdout, answer)
        except (BrokenPipeError, ConnectionResetError):  # the env's process has gone: so does its worker, quietly
            return


if __name__ == "__main__":
    from sweeper_env.env import optimum

    optimum.NOTICE_S = math.inf  # the worker is in the background: no "still optimising" lines from it
    serve()
    # gone at once: a normal shutdown would wait for the reader thread's lock on stdin, which it may hold in a
    # read when the env's process left (a "could not acquire lock" fatal error); every answer is flushed
    os._exit(0)
