"""Training-time evaluation on a fixed set of episodes, as success rate and time ratio against steps.

The same episodes at every evaluation (seeded, or the listed queries of a suite), the deterministic
policy, and the figures the final evaluation reports: so a learning curve shows progress on the
benchmark's own measure, not the (normalised, shaped) return. Each point is appended to
``eval/curve.json``; the best model so far (highest success rate, then lowest mean time ratio) is kept
as ``best_model.zip``.
"""

from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path
from typing import Callable

from stable_baselines3.common.callbacks import BaseCallback

from .base import SB3Agent
from .evaluate import run_episodes, summarize


class QueryEvalCallback(BaseCallback):
    """Every ``eval_freq`` environment steps, run the policy on the fixed episodes and record the figures."""

    def __init__(self, make_env: Callable, eval_freq: int, out_dir: Path, kind: str, task: str,
                 episodes: int = 5, seed: int = 0, queries: list[dict] | None = None, start_heading=None,
                 wall_offset: float = 0.0):
        super().__init__(verbose=0)
        self.make_env, self.eval_freq, self.out_dir = make_env, int(eval_freq), Path(out_dir)
        self.kind, self.task, self.seed, self.queries = kind, task, seed, queries
        self.episodes = len(queries) if queries is not None else episodes
        self.curve_file = self.out_dir / "eval" / "curve.json"
        self._next = None
        self.best = None
        self.wall_offset = float(wall_offset)  # learning seconds of earlier sessions of a resumed run
        self._t0 = time.perf_counter()

    def _on_training_start(self) -> None:
        self._t0 = time.perf_counter()
        points = curve(self.out_dir)
        # the best model's rank is kept beside it, so a curve lost or moved aside does not reset it (a worse
        # model would then overwrite the best)
        self.best = max([_rank(p) for p in points] + [r for r in [best_rank(self.out_dir)] if r is not None],
                        default=None)
        self._next = (self.num_timesteps // self.eval_freq + 1) * self.eval_freq
        due = self.num_timesteps > 0 and self.num_timesteps % self.eval_freq == 0
        if not points or (due and int(points[-1]["timesteps"]) < self.num_timesteps):
            # the starting point (a cloned policy may be the best there is), or a resume from the checkpoint
            # of an evaluation step whose evaluation was interrupted: it is run again
            self.evaluate()

    def _on_step(self) -> bool:
        if self.num_timesteps >= self._next:
            self._next += self.eval_freq
            self.evaluate()
        return True

    def evaluate(self) -> dict:
        env = self.make_env()
        infos, _ = run_episodes(SB3Agent(self.model, self.kind), env, self.episodes, self.seed, self.queries)
        env.close()
        s = summarize(infos, self.task, self.kind)
        point = {"timesteps": int(self.num_timesteps), "episodes": s["episodes"], "success_rate": s["success_rate"],
                 "time_ratio_mean": s["time_ratio_mean"], "length_ratio_mean": s["length_ratio_mean"],
                 "collisions": s["collisions"], "rollovers": s["rollovers"], "timeouts": s["timeouts"],
                 "wall_s": self.wall_offset + time.perf_counter() - self._t0}
        points = curve(self.out_dir) + [point]
        self.curve_file.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.curve_file.with_name(f".curve-{os.getpid()}.json")
        tmp.write_text(json.dumps(points, indent=1))
        tmp.replace(self.curve_file)  # atomic: a killed run never leaves half a curve
        if self.best is None or _rank(point) > self.best:
            self.best = _rank(point)
            self.model.save(str(self.out_dir / "best_model.zip"))
            rank = self.out_dir / BEST_RANK_FILE
            tmp = rank.with_name(f".best-{os.getpid()}.json")
            tmp.write_text(json.dumps({k: point[k] for k in ("timesteps", "success_rate", "time_ratio_mean")}))
            tmp.replace(rank)
        for key in ("success_rate", "time_ratio_mean"):
            if math.isfinite(point[key]):
                self.logger.record(f"eval/{key}", point[key])
        return point


#: Beside best_model.zip: the curve point it was chosen at (its rank survives a damaged curve).
BEST_RANK_FILE = "best_model.json"


def best_rank(run_dir: Path) -> tuple[float, float] | None:
    """The rank of the run's best model, from the file beside it (None if there is none or it is unreadable)."""
    try:
        point = json.loads((Path(run_dir) / BEST_RANK_FILE).read_text())
        return _rank({"success_rate": float(point["success_rate"]), "time_ratio_mean": float(point["time_ratio_mean"])})
    except (OSError, ValueError, TypeError, KeyError):
        return None


def _rank(point: dict) -> tuple[float, float]:
    ratio = point["time_ratio_mean"]
    return point["success_rate"], -(ratio if math.isfinite(ratio) else math.inf)


def curve(run_dir: Path) -> list[dict]:
    """The evaluation points a run recorded so far (none if it has not evaluated yet)."""
    file = Path(run_dir) / "eval" / "curve.json"
    return json.loads(file.read_text()) if file.exists() else []
