"""Learning-curve figure like the paper's Fig. RL(B): return and success vs steps."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

#: Fig. 5B at the end of training: episode return 25–30, success rate 70–80 % [fraction].
PAPER_FINAL_RETURN = (25.0, 30.0)
PAPER_FINAL_SUCCESS = (0.70, 0.80)


def _smooth(y: np.ndarray, window: int = 5) -> np.ndarray:
    if len(y) < window:
        return y
    kernel = np.ones(window) / window
    head = [y[: i + 1].mean() for i in range(window - 1)]
    return np.concatenate([head, np.convolve(y, kernel, mode="valid")])


def plot_learning_curve(
    eval_csv: Path, png: Path, baseline: tuple[float, float], title: str = ""
) -> None:
    """Eval return (left) and success rate (right) vs steps; random baseline dashed, the
    paper's end-of-training Fig. 5B range shaded; the title names the recipe and env
    version."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with eval_csv.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6), constrained_layout=True)
    if title:
        fig.suptitle(title, fontsize=10)
    if rows:
        steps = np.array([float(r["steps"]) for r in rows])
        success = np.array([float(r["success_rate"]) for r in rows]) * 100.0
        ret = np.array([float(r["mean_return"]) for r in rows])
        for ax, y in zip(axes, (ret, success), strict=True):
            ax.plot(steps, y, "o-", color="tab:blue", alpha=0.3, lw=1, ms=3, label="evaluation")
            ax.plot(steps, _smooth(y), color="tab:blue", lw=2, label="smoothed")
    paper = (PAPER_FINAL_RETURN, tuple(100.0 * v for v in PAPER_FINAL_SUCCESS))
    for ax, band in zip(axes, paper, strict=True):
        ax.axhspan(*band, color="0.85", label="paper Fig. 5B, end of training")
    axes[0].axhline(baseline[1], color="k", ls="--", lw=1, label="random policy")
    axes[1].axhline(baseline[0] * 100.0, color="k", ls="--", lw=1, label="random policy")
    axes[0].set(xlabel="environment steps", ylabel="episode return")
    axes[1].set(xlabel="environment steps", ylabel="success rate [%]", ylim=(0, 100))
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(loc="lower right", fontsize=8)
    fig.savefig(png, dpi=120)
    plt.close(fig)
