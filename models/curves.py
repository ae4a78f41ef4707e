"""Learning-curve figure like the paper's Fig. RL(B): return and success vs steps."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _smooth(y: np.ndarray, window: int = 5) -> np.ndarray:
    if len(y) < window:
        return y
    kernel = np.ones(window) / window
    head = [y[: i + 1].mean() for i in range(window - 1)]
    return np.concatenate([head, np.convolve(y, kernel, mode="valid")])


def plot_learning_curve(eval_csv: Path, png: Path, baseline: tuple[float, float]) -> None:
    """Eval return (left) and success rate (right) vs steps; random baseline dashed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = np.atleast_2d(np.loadtxt(eval_csv, delimiter=",", skiprows=1))
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6), constrained_layout=True)
    if data.size:
        steps, success, ret = data[:, 0], data[:, 1] * 100.0, data[:, 2]
        for ax, y in zip(axes, (ret, success), strict=True):
            ax.plot(steps, y, "o-", color="tab:blue", alpha=0.3, lw=1, ms=3, label="evaluation")
            ax.plot(steps, _smooth(y), color="tab:blue", lw=2, label="smoothed")
    axes[0].axhline(baseline[1], color="k", ls="--", lw=1, label="random policy")
    axes[1].axhline(baseline[0] * 100.0, color="k", ls="--", lw=1, label="random policy")
    axes[0].set(xlabel="environment steps", ylabel="episode return")
    axes[1].set(xlabel="environment steps", ylabel="success rate [%]", ylim=(0, 100))
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(loc="lower right", fontsize=8)
    fig.savefig(png, dpi=120)
    plt.close(fig)
