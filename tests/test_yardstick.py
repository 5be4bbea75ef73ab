"""The yardstick worker: its answers are the planner's own, it never makes an episode wait for work it has
not started, and where it cannot run the env computes the optimum itself."""

import io
import threading

import numpy as np
import pytest

from sweeper_env.env import SweeperEnv, optimum, yardstick
from sweeper_env.planner import planner_for
from sweeper_env.scene import default_scene


def queries(n: int, seed: int = 31):
    env = SweeperEnv(task="random")
    out = []
    for k in range(n):
        points, heading, _ = env.draw_episode(seed=seed + k)
        out.append(optimum.rounded(points, heading))
    return out


def test_worker_answers_equal_the_in_process_planner(monkeypatch, tmp_path):
    monkeypatch.setenv("SWEEPER_ENV_CACHE", str(tmp_path))
    worker = yardstick.Worker()
    try:
        scene = default_scene()
        asked = queries(4)
        ids = [worker.submit(scene, pts, h) for pts, h in asked]
        assert None not in ids
        for rid, (pts, h) in zip(ids, asked):
            ok, answer = worker.take(rid, queued=True)
            assert ok
            expected = optimum._fastest_computed(scene, pts, h)
            assert answer["time"] == expected["time"] and answer["pieces"] == expected["pieces"]
        # the shortest path itself, as the episode's length yardstick asks for it
        planner = planner_for(scene)
        for pts, h in asked:
            ok, path = worker.take(worker.submit(scene, pts, h, "shortest"), queued=True)
            expected = planner.shortest(np.array(pts[0]), np.array(pts[1]), h)
            assert ok and path.length == expected.length and path.to_dicts() == expected.to_dicts()
    finally:
        worker.close()


def test_serve_skips_withdrawn_requests_and_sends_planning_errors_back():
    """The worker's loop, run in this process on in-memory pipes."""
    scene = default_scene()
    (pts, h), = queries(1, seed=77)
    requests = io.BytesIO()
    yardstick._send(requests, ("scene", 0, scene))  # a scene goes once; requests name it by its key
    yardstick._send(requests, ("fastest", 0, (0, pts, h)))
    yardstick._send(requests, ("withdraw", 1, None))
    yardstick._send(requests, ("fastest", 1, (0, pts, h)))  # withdrawn before it arrived: skipped
    yardstick._send(requests, ("fastest", 2, (0, ((0.0, 0.0), (0.0, 0.0)), None)))  # start = goal: refused
    yardstick._send(requests, ("forget", 0, None))  # after the requests before it, not when it arrives
    yardstick._send(requests, ("scene", 3, scene))
    yardstick._send(requests, ("fastest", 3, (3, pts, h)))
    requests.seek(0)

    class Sink(io.BytesIO):
        def close(self):  # keep the bytes readable after serve() returns
            pass

    answers = Sink()
    done = threading.Event()

    def run():
        yardstick.serve(requests, answers)
        done.set()

    threading.Thread(target=run, daemon=True).start()
    assert done.wait(120)
    answers.seek(0)
    got = []
    while True:
        try:
            got.append(yardstick._receive(answers))
        except EOFError:
            break
    kinds = [(k, rid) for k, rid, _ in got]
    assert kinds == [("started", 0), ("done", 0), ("started", 2), ("failed", 2), ("started", 3), ("done", 3)]
    assert got[1][2]["time"] == got[5][2]["time"] == optimum._fastest_computed(scene, pts, h)["time"]
    assert isinstance(got[3][2], ValueError)


def test_worker_sends_each_scene_once_and_again_once_forgotten(monkeypatch, tmp_path):
    """Requests name their scene by a key (a scene is pickled once, not at every reset); beyond MAX_SCENES the
    oldest is forgotten and sent again when asked for: the answers stay the planner's own."""
    from sweeper_env.scene import scene_distribution

    monkeypatch.setenv("SWEEPER_ENV_CACHE", str(tmp_path))
    monkeypatch.setattr(yardstick, "MAX_SCENES", 1)
    sent = []

    class Outbox:  # the worker's queue, recording what goes out
        def __init__(self, inner):
            self.inner = inner

        def put(self, message):
            sent.append(message[0] if message is not None else None)
            self.inner.put(message)

        def get(self):
            return self.inner.get()

    worker = yardstick.Worker()
    worker._outbox = Outbox(worker._outbox)
    try:
        scenes = [default_scene(), scene_distribution("random").draw(5)]
        asked = [(scenes[k], ((1.0, 1.0), (40.0 + 5 * k, 30.0 + 3 * k)), None) for k in (0, 0, 1, 1, 0)]
        ids = [worker.submit(*q) for q in asked]
        for rid, (scene, pts, h) in zip(ids, asked):
            ok, answer = worker.take(rid, queued=True)
            assert ok and answer["time"] == optimum._fastest_computed(scene, pts, h)["time"]
    finally:
        worker.close()
    assert sent[:10] == ["scene", "fastest", "fastest", "scene", "forget", "fastest", "fastest", "scene", "forget",
                         "fastest"]


@pytest.mark.parametrize("worker_on", ["1", "0"])
def test_episodes_report_the_same_yardstick_with_and_without_the_worker(worker_on, monkeypatch, tmp_path):
    from agents.rollout import rollout
    from agents.tracker import Tracker

    monkeypatch.setenv("SWEEPER_ENV_CACHE", str(tmp_path))
    monkeypatch.setenv("SWEEPER_ENV_YARDSTICK_WORKER", worker_on)
    monkeypatch.setattr(yardstick, "_worker", None)
    env = SweeperEnv(task="random", speed_limiter=True)
    info, _ = rollout(env, Tracker(), seed=5)
    assert info["cause"] == "goal"
    pts, h = optimum.rounded(list(env.episode.points), env.episode.heading)
    assert info["optimal_time"] == optimum._fastest_computed(env.scene, pts, h)["time"]
    shortest = planner_for(env.scene).shortest(np.array(pts[0]), np.array(pts[1]), h)
    assert info["optimal_length"] == shortest.length
    # kept in this process, the worker's answers too: the same query asks the worker nothing again
    assert optimum.fastest_known(env.scene, pts, h) and optimum.shortest_known(env.scene, pts, h)
    assert (yardstick._worker is not None) == (worker_on == "1")


def test_no_worker_inside_a_daemonic_process(monkeypatch):
    import multiprocessing

    monkeypatch.setattr(yardstick, "_worker", None)
    monkeypatch.setattr(multiprocessing.current_process(), "daemon", True, raising=False)
    assert yardstick.worker() is None
    prefetch = yardstick.Prefetch(default_scene(), ((0.0, 0.0), (300.0, 300.0)), None)
    assert prefetch.result() is None  # nothing asked: the env computes it itself


def test_a_failed_episode_withdraws_its_request(monkeypatch):
    withdrawn = []
    monkeypatch.setattr(yardstick.Prefetch, "withdraw", lambda self: withdrawn.append(True))
    env = SweeperEnv(task="random")
    env.reset(seed=3)
    assert "prefetch" in env.episode._lazy or not yardstick.worker()
    while True:
        _, _, term, trunc, info = env.step(np.array([1.0, 1.0]))  # full speed, tightest turn: a rollover
        if term or trunc:
            break
    assert info["cause"] != "goal" and (withdrawn or yardstick.worker() is None)


def test_the_worker_leaves_quietly_when_its_env_process_has_gone():
    """A process that exits while its worker answers closed the pipe: the worker printed a BrokenPipeError
    traceback into the user's terminal. It returns instead."""
    scene = default_scene()
    (pts, h), = queries(1, seed=78)
    requests = io.BytesIO()
    yardstick._send(requests, ("fastest", 0, (scene, pts, h)))
    requests.seek(0)

    class Gone(io.BytesIO):
        def write(self, data):
            raise BrokenPipeError(32, "Broken pipe")

    yardstick.serve(requests, Gone())  # returns, raising nothing
