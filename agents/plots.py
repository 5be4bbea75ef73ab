"""The learning curve of a run: success rate and mean time ratio on its fixed evaluation episodes."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def learning_curve(run_dirs, filename: Path, labels=None) -> bool:
    """Plot success rate and mean time ratio against environment steps for one or more runs (e.g. seeds);
    False if none has evaluated yet."""
    from .callbacks import curve

    dirs = [Path(run_dirs)] if isinstance(run_dirs, (str, Path)) else [Path(d) for d in run_dirs]
    runs = [(d, curve(d)) for d in dirs]
    runs = [(d, c) for d, c in runs if c]
    if not runs:
        return False
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (top, bottom) = plt.subplots(2, 1, figsize=(6, 5), sharex=True)
    for k, (d, points) in enumerate(runs):
        steps = np.array([p["timesteps"] for p in points])
        label = labels[k] if labels else d.name
        top.plot(steps, [100 * p["success_rate"] for p in points], marker=".", label=label)
        bottom.plot(steps, [p["time_ratio_mean"] for p in points], marker=".", label=label)
    top.set_ylabel("success (%)")
    top.set_ylim(-5, 105)
    bottom.set_ylabel("time / optimum")
    bottom.set_xlabel("environment steps")
    for ax in (top, bottom):
        ax.grid(alpha=0.3)
    top.legend(fontsize=8)
    fig.savefig(filename, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return True
