"""The learning curve of a run: periodic deterministic evaluations (EvalCallback's evaluations.npz)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def learning_curve(run_dir: Path, filename: Path) -> bool:
    """Plot mean evaluation return against training steps; False if the run has no evaluations yet."""
    file = Path(run_dir) / "eval" / "evaluations.npz"
    if not file.exists():
        return False
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = np.load(file)
    steps, results = data["timesteps"], data["results"]
    fig, ax = plt.subplots(figsize=(6, 3.5))
    mean, lo, hi = results.mean(axis=1), results.min(axis=1), results.max(axis=1)
    ax.plot(steps, mean, color="tab:orange", label="mean evaluation return")
    ax.fill_between(steps, lo, hi, color="tab:orange", alpha=0.2, label="min-max")
    ax.set_xlabel("environment steps")
    ax.set_ylabel("return")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.savefig(filename, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return True
