"""The core: its compiled loops (numba) against its numpy reference, step for step, and what both views
(the single env and the vector env) share."""

from contextlib import contextmanager

import numpy as np
import pytest

from agents.tracker import Tracker
from sweeper_env import kernels
from sweeper_env.env import SweeperEnv
from sweeper_env.env.config import EnvConfig, option_names
from sweeper_env.env.core import REWARD_TERMS
from sweeper_env.env.episode import Cause
from sweeper_env.env.vector import SweeperVectorEnv

needs_numba = pytest.mark.skipif(not kernels.AVAILABLE, reason="numba is not installed (pip install 'sweeper-env[fast]')")


@contextmanager
def numpy_only(monkeypatch):
    """Every kernel off: the world, the geometry and the core run their numpy code."""
    with monkeypatch.context() as m:
        m.setattr(kernels, "AVAILABLE", False)
        yield


def _flat(info: dict, prefix: str = "") -> dict:
    out = {}
    for key, value in info.items():
        if isinstance(value, dict):
            out.update(_flat(value, f"{prefix}{key}."))
        else:
            out[prefix + key] = value
    return out


def _same(a, b, what: str) -> None:
    if isinstance(a, dict):
        assert list(a) == list(b), what
        for key in a:
            _same(a[key], b[key], f"{what}[{key}]")
        return
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape, what
    if a.dtype == object or a.dtype.kind in "USb":
        assert a.tolist() == b.tolist(), what
    else:
        assert np.allclose(a.astype(float), b.astype(float), rtol=0, atol=1e-9, equal_nan=True), what


CASES = [
    dict(task="random", route_hint=True, speed_limiter=True),
    dict(task="random", near_penalty=3.0, near_margin=2.0, safety_margin=0.3),
    dict(task="O-A-B-C-O", route_hint=True, obs_mode="dict"),
    dict(task="O-B", terminate_on_violation=False, start_heading="random"),
    dict(task="random", obs_mode="goal", speed_limiter=True, max_episode_steps=60),
    dict(task="O-A", lidar_fov_deg=120.0, n_rays=7, control_period=0.3),
]


@needs_numba
@pytest.mark.parametrize("kwargs", CASES, ids=lambda k: "-".join(f"{v}" for v in k.values()))
def test_compiled_step_equals_the_numpy_reference(kwargs, monkeypatch):
    n, seed = 6, 17
    compiled = SweeperVectorEnv(n, **kwargs)
    with numpy_only(monkeypatch):
        reference = SweeperVectorEnv(n, **kwargs)
        assert not reference.core.compiled and reference.observation.compiled_parts == 0
    assert compiled.core.compiled and compiled.observation.compiled_parts
    obs_c, info_c = compiled.reset(seed=seed)
    with numpy_only(monkeypatch):
        obs_r, info_r = reference.reset(seed=seed)
    _same(obs_c, obs_r, "reset obs")
    _same(info_c, info_r, "reset info")
    rng = np.random.default_rng(seed)
    causes, violations = set(), 0
    for step in range(300):
        # sub-envs 0-1 drive fast at random (rollovers, crashes), 2-3 slowly, 4-5 gently forward (goals)
        a = rng.uniform(-1, 1, (n, 2))
        a[2:4] = a[2:4] * [0.3, 1.0] - [0.4, 0.0]
        a[4:] = a[4:] * [0.2, 0.3] + [0.3, 0.0]
        out_c = compiled.step(a)
        with numpy_only(monkeypatch):
            out_r = reference.step(a)
        for name, x, y in zip(("obs", "reward", "terminated", "truncated"), out_c[:4], out_r[:4]):
            _same(x, y, f"step {step} {name}")
        _same(_flat(out_c[4]), _flat(out_r[4]), f"step {step} info")
        for i in np.flatnonzero(out_c[2] | out_c[3]):
            causes.add(str(out_c[4]["cause"][i]))
        violations += int((out_c[4]["cost"] > 0).sum())
    assert violations, "no rule was broken: the run proves nothing about violations"
    assert kwargs.get("terminate_on_violation") is False or {"collision", "rollover", "out_of_bounds"} & causes, causes


@needs_numba
def test_single_env_compiled_equals_numpy_along_the_tracker(monkeypatch):
    kwargs = dict(task="random", route_hint=True, speed_limiter=True)
    compiled = SweeperEnv(**kwargs)
    with numpy_only(monkeypatch):
        reference = SweeperEnv(**kwargs)
    tracker = Tracker()
    for seed in (3, 4):
        obs_c, _ = compiled.reset(seed=seed)
        with numpy_only(monkeypatch):
            obs_r, _ = reference.reset(seed=seed)
        tracker.reset(compiled)
        while True:
            a = tracker.act(obs_c, compiled)
            obs_c, r_c, te, tr, info_c = compiled.step(a)
            with numpy_only(monkeypatch):
                obs_r, r_r, te_r, tr_r, info_r = reference.step(a)
            _same(obs_c, obs_r, "obs")
            assert (te, tr) == (te_r, tr_r) and r_c == pytest.approx(r_r, abs=1e-9)
            _same(_flat(info_c), _flat(info_r), "info")
            if te or tr:
                assert info_c["cause"] == "goal"
                break


def test_reward_is_the_sum_of_the_named_terms_of_one_table():
    env = SweeperEnv(task="random", near_penalty=2.0, near_margin=3.0)
    env.reset(seed=5)
    rng = np.random.default_rng(0)
    for _ in range(100):
        _, reward, term, trunc, info = env.step(rng.uniform(-1, 1, 2))
        assert [k for k in info if k.startswith("reward_")] == [f"reward_{t.name}" for t in REWARD_TERMS]
        assert reward == pytest.approx(sum(info[f"reward_{t.name}"] for t in REWARD_TERMS), abs=1e-12)
        if term or trunc:
            env.reset()


def test_config_refuses_unknown_options_and_is_shared_by_both_views():
    with pytest.raises(TypeError, match="unknown env option"):
        EnvConfig.from_kwargs(tsk="O-A")
    with pytest.raises(TypeError):
        SweeperVectorEnv(2, tsk="O-A")
    with pytest.raises(ValueError, match="control_period"):
        SweeperVectorEnv(2, control_period=-1)
    env = SweeperEnv(task="O-B", speed_limiter=True)
    venv = SweeperVectorEnv(2, task="O-B", speed_limiter=True)
    assert env.config == venv.config
    # the env's signature and the config's fields are one list of options, with the same defaults
    import inspect

    params = inspect.signature(SweeperEnv.__init__).parameters
    assert [p for p in params if p != "self"] == option_names()
    defaults = EnvConfig()
    for name in option_names():
        if name not in ("scene", "start_heading"):  # normalised: the loaded scene, "random" for the random task
            assert params[name].default == getattr(defaults, name), name


def test_cause_codes_name_every_ending_and_the_loops_use_the_same():
    from sweeper_env.env import core
    from sweeper_env.kernels import step as ks

    assert str(Cause(0)) == "" and {str(c) for c in Cause if c} == {"goal", "collision", "rollover", "out_of_bounds",
                                                                     "time_limit"}
    assert all(c == str(c) and Cause.of(str(c)) is c and Cause.of(int(c)) is c for c in Cause)
    assert Cause.GOAL != "collision" and f"{Cause.TIME_LIMIT}" == "time_limit" and f"{Cause.GOAL:>5}" == " goal"
    with pytest.raises(ValueError, match="unknown cause 'crash'"):
        Cause.of("crash")
    for name in ("GOES_ON", "GOAL", "COLLISION", "ROLLOVER", "OUT_OF_BOUNDS", "TIME_LIMIT"):
        assert getattr(ks, f"C_{name}") == getattr(core, name), name


@pytest.mark.parametrize("kwargs, options", [
    ({"task": "random"}, {}),
    ({"task": "random", "start_heading": [1.56, 1.58]}, {}),  # facing up: starts under the top wall are drawn again
    ({"task": "random"}, {"start": (400.0, 60.0)}),
    ({"task": "random", "start_heading": "random"}, {"goal": (700.0, 640.0)}),
    ({"task": "O-A-B-C-O", "start_heading": "random"}, {}),
    ({"task": "moving"}, {}),
], ids=["random", "interval", "given-start", "given-goal", "tour", "movers"])
def test_a_batch_of_draws_is_the_draws_one_by_one(kwargs, options):
    """The vector env's batched draw (one legality query for every sub-env still drawing) gives each generator
    the episode a draw of its own gives it, and leaves each generator in the same state."""
    sampler = SweeperEnv(**kwargs).unwrapped.core.sampler
    seeds = range(48)
    batch_rngs = [np.random.default_rng(s) for s in seeds]
    batch = sampler.draw_many(batch_rngs, options)
    for s, rng_after, drawn in zip(seeds, batch_rngs, batch):
        rng = np.random.default_rng(s)
        alone = sampler.draw(rng, options)
        assert len(drawn[0]) == len(alone[0]) and all(np.array_equal(a, b) for a, b in zip(drawn[0], alone[0]))
        assert drawn[1:] == alone[1:] and repr(drawn.movers) == repr(alone.movers)  # reprs: floats to the last bit
        assert rng_after.random() == rng.random()


def test_the_samplers_uniform_is_numpys_to_the_last_bit():
    from sweeper_env.env.sampler import uniform

    a, b = np.random.default_rng(9), np.random.default_rng(9)
    lo, hi = np.array([-3.7, 12.1]), np.array([911.3, 640.9])
    for _ in range(2000):
        assert np.array_equal(uniform(a, lo, hi - lo, (8, 2)), b.uniform(lo, hi, (8, 2)))
        assert uniform(a, 0.5, 1.5 - 0.5) == float(b.uniform(0.5, 1.5))
