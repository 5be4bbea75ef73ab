"""A training run's folder: its checkpoints, files written whole or not at all, the stop on a signal, and
resuming (what must match, the learning curve trimmed to the resumed step)."""

from __future__ import annotations

import json
import os
import re
import signal
import sys
import zipfile
from pathlib import Path
from typing import Callable

#: The exit status after a signal stopped training: 128 + its number, as a shell reports a killed command.
SIGNAL_EXIT = {signal.SIGINT: 130, signal.SIGTERM: 143}
#: What a resumed run must share with the run it continues, unless --allow-mismatch.
RESUME_KEYS = ("task", "algo", "env_id", "seed", "n_envs", "env_kwargs", "hyperparams")


def warn(message: str) -> None:
    print(f"warning: {message}", file=sys.stderr)


def checkpoints(folder: Path) -> list[tuple[int, Path, Path | None]]:
    """The checkpoints in ``folder``, newest first: (steps, model file, its normalisation file or None)."""
    found = []
    for f in folder.glob("rl_model_*_steps.zip"):
        m = re.fullmatch(r"rl_model_(\d+)_steps\.zip", f.name)
        if m:
            norm = folder / f"rl_model_vecnormalize_{m.group(1)}_steps.pkl"
            found.append((int(m.group(1)), f, norm if norm.exists() else None))
    return sorted(found, reverse=True)


def atomic(target: Path, write: Callable[[str], object]) -> None:
    """``write(path)`` to a temporary name beside ``target``, then rename it over ``target``: a kill mid-write
    leaves the old file whole."""
    tmp = target.with_name(f".{target.name}.{os.getpid()}.tmp")
    write(str(tmp))
    os.replace(tmp, target)


def zip_ok(file: Path) -> bool:
    """Whether ``file`` is a whole zip archive (SB3's own writes are not atomic, so a kill can truncate one)."""
    try:
        with zipfile.ZipFile(file) as z:
            return z.testzip() is None
    except (OSError, zipfile.BadZipFile):
        return False


class SignalStop:
    """While active, SIGINT and SIGTERM only record the signal (training checks it at every step); the
    previous handlers come back at the first signal, so a second one acts at once."""

    def __init__(self):
        self.signum: int | None = None
        self._previous: dict = {}

    def _handle(self, signum, frame) -> None:
        self.signum = signum
        self._restore()

    def _restore(self) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous = {}

    def __enter__(self) -> "SignalStop":
        self._previous = {sig: signal.signal(sig, self._handle) for sig in SIGNAL_EXIT}
        return self

    def __exit__(self, *exc) -> None:
        self._restore()


def _plain(value):
    """``value`` as JSON sees it (tuples are lists), to compare a command line with a stored config."""
    return json.loads(json.dumps(value, default=repr))


def mismatches(stored: dict | None, current: dict) -> list[str]:
    """How the command line's run settings differ from the run's config.json (n_timesteps may differ)."""
    if stored is None:
        return ["the run directory has no readable config.json to compare with"]
    out = []
    for key in RESUME_KEYS:
        old, new = _plain(stored.get(key)), _plain(current[key])
        if key == "hyperparams":
            old, new = ({k: v for k, v in (d or {}).items() if k != "n_timesteps"} for d in (old, new))
        if key in stored and old != new:
            out.append(f"{key}: the run has {old!r}, this command line {new!r}")
    return out


def trim_curve(out: Path, steps: int) -> None:
    """Before resuming at ``steps``: drop learning-curve points after it (they evaluated training the resume
    discards), so the curve goes on from there; an unreadable curve is moved aside with a warning."""
    file = out / "eval" / "curve.json"
    if not file.exists():
        return
    try:
        points = json.loads(file.read_text())
        kept = [p for p in points if int(p["timesteps"]) <= steps]
    except (OSError, ValueError, TypeError, KeyError) as exc:  # TypeError, KeyError: not a list of points
        aside = file.with_name(file.name + ".unreadable")
        os.replace(file, aside)
        warn(f"{file} is unreadable ({exc}); moved to {aside}, the learning curve starts again")
        return
    if len(kept) < len(points):
        print(f"dropping {len(points) - len(kept)} learning-curve points after step {steps}")
        atomic(file, lambda f: Path(f).write_text(json.dumps(kept, indent=1)))


def save_state(model, out: Path, ckpt_dir: Path) -> list[str]:
    """The model and its normalisation as model.zip, vecnormalize.pkl and a checkpoint at this step (so a
    resume continues from here), each written atomically; returns the files written."""
    steps = model.num_timesteps
    norm = model.get_vec_normalize_env()
    ckpt_dir.mkdir(parents=True, exist_ok=True)
    files = [(out / "model.zip", model.save)]
    if norm is not None:  # a checkpoint's normalisation first: its model file means both are whole
        files += [(out / "vecnormalize.pkl", norm.save), (ckpt_dir / f"rl_model_vecnormalize_{steps}_steps.pkl", norm.save)]
    files.append((ckpt_dir / f"rl_model_{steps}_steps.zip", model.save))
    for target, write in files:
        atomic(target, write)
    return [str(target.relative_to(out)) for target, _ in files]
