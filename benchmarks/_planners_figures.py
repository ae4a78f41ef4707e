"""Fig. 3-style PNGs for ``parkour bench planners`` (matplotlib, Agg backend)."""

from __future__ import annotations

import statistics
from pathlib import Path
from typing import Any

import numpy as np


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _draw_arena(ax: Any, problem: Any) -> None:
    from matplotlib.patches import Circle

    for c, r in zip(problem.centers, problem.radii, strict=True):
        ax.add_patch(Circle(tuple(c), r, color="0.8", zorder=1))
    ax.plot(*problem.start, "o", color="red", zorder=5)
    ax.plot(*problem.goal, "o", color="gold", zorder=5)
    if problem.bounds is not None:
        ax.set_xlim(0, problem.bounds[0])
        ax.set_ylim(problem.bounds[1], 0)  # image coordinates: y down
    ax.set_aspect("equal")
    ax.tick_params(labelsize=6)


def _colours(methods: list[str]) -> dict[str, Any]:
    cmap = _plt().get_cmap("tab20")
    return {m: cmap(k % 20) for k, m in enumerate(methods)}


def _first_run(rows: list[dict[str, Any]], count: int, method: str) -> dict[str, Any] | None:
    return next(
        (r for r in rows if r["obstacles"] == count and r["method"] == method and r["valid"]),
        None,
    )


def _examples(rows: list[dict[str, Any]], problems: dict[int, Any], path: Path) -> Path:
    plt = _plt()
    counts = sorted(problems)
    count = counts[len(counts) // 2]
    methods = list(dict.fromkeys(r["method"] for r in rows))
    colours = _colours(methods)
    fig, ax = plt.subplots(figsize=(6, 6))
    _draw_arena(ax, problems[count])
    for m in methods:
        row = _first_run(rows, count, m)
        if row is not None and len(row["waypoints"]):
            w = np.asarray(row["waypoints"])
            ax.plot(w[:, 0], w[:, 1], lw=1, color=colours[m], label=m, zorder=3)
    ax.set_title(f"(A) example paths, arena with {count} obstacles (run 0)", fontsize=8)
    ax.legend(fontsize=5, loc="lower left")
    fig.savefig(path, dpi=130, bbox_inches="tight")
    plt.close(fig)
    return path


def _arenas(rows: list[dict[str, Any]], problems: dict[int, Any], path: Path) -> Path:
    plt = _plt()
    counts = sorted(problems)
    cols = min(3, len(counts))
    rows_n = -(-len(counts) // cols)
    fig, axes = plt.subplots(rows_n, cols, figsize=(3.2 * cols, 3.2 * rows_n), squeeze=False)
    for ax, count in zip(axes.ravel(), counts, strict=False):
        _draw_arena(ax, problems[count])
        row = _first_run(rows, count, "optimal")
        if row is not None:
            w = np.asarray(row["waypoints"])
            ax.plot(w[:, 0], w[:, 1], lw=1, color="C0")
        ax.set_title(f"{count} obstacles", fontsize=7)
    for ax in axes.ravel()[len(counts) :]:
        ax.axis("off")
    fig.suptitle("(B) arenas and the exact optimum", fontsize=9)
    fig.savefig(path, dpi=130, bbox_inches="tight")
    plt.close(fig)
    return path


def _dots(rows: list[dict[str, Any]], key: str, log: bool, title: str, path: Path) -> Path:
    plt = _plt()
    methods = list(dict.fromkeys(r["method"] for r in rows))
    colours = _colours(methods)
    counts = sorted({r["obstacles"] for r in rows})
    fig, ax = plt.subplots(figsize=(8, 4))
    width = 0.8 / max(1, len(methods))
    for k, m in enumerate(methods):
        for i, count in enumerate(counts):
            ys = [r[key] for r in rows if r["method"] == m and r["obstacles"] == count]
            ys = [y for y in ys if y is not None]
            xs = np.full(len(ys), i - 0.4 + (k + 0.5) * width)
            ax.plot(xs, ys, ".", ms=3, color=colours[m], label=m if i == 0 else None)
    ax.set_xticks(range(len(counts)), [str(c) for c in counts])
    ax.set_xlabel("obstacles")
    ax.set_ylabel(key)
    if log:
        ax.set_yscale("log")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=5, ncol=2, bbox_to_anchor=(1.01, 1), loc="upper left")
    fig.savefig(path, dpi=130, bbox_inches="tight")
    plt.close(fig)
    return path


def _means(rows: list[dict[str, Any]], method: str, count: int | None) -> tuple[float, float]:
    group = [r for r in rows if r["method"] == method and count in (None, r["obstacles"])]
    lengths = [r["length"] for r in group if r["valid"]]
    ratios = [r["ratio_to_optimal"] for r in group if r["valid"]]
    ms = statistics.fmean(r["elapsed_ms"] for r in group)
    value = lengths if count is not None else ratios
    return ms, statistics.fmean(value) if value else float("nan")


def _tradeoff(rows: list[dict[str, Any]], path: Path, aggregate: bool) -> Path:
    plt = _plt()
    methods = list(dict.fromkeys(r["method"] for r in rows))
    colours = _colours(methods)
    counts: list[int | None] = [None] if aggregate else sorted({r["obstacles"] for r in rows})
    fig, ax = plt.subplots(figsize=(6, 4))
    for m in methods:
        pts = np.array([_means(rows, m, c) for c in counts])
        ax.plot(pts[:, 0], pts[:, 1], "o", ms=4, color=colours[m], label=m)
    ax.set_xscale("log")
    ax.set_xlabel("mean time [ms]")
    ax.set_ylabel("mean ratio to optimal" if aggregate else "mean length [px]")
    title = "(F) aggregate over arenas" if aggregate else "(E) mean length vs mean time"
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=5, ncol=2, bbox_to_anchor=(1.01, 1), loc="upper left")
    fig.savefig(path, dpi=130, bbox_inches="tight")
    plt.close(fig)
    return path


def write_figures(rows: list[dict[str, Any]], problems: dict[int, Any], out: Path) -> list[Path]:
    """All six panels of Fig. 3 as separate PNGs in ``out``."""
    return [
        _examples(rows, problems, out / "fig3a_examples.png"),
        _arenas(rows, problems, out / "fig3b_arenas.png"),
        _dots(rows, "length", False, "(C) path length per run [px]", out / "fig3c_length.png"),
        _dots(rows, "elapsed_ms", True, "(D) time per run [ms]", out / "fig3d_time.png"),
        _tradeoff(rows, out / "fig3e_tradeoff.png", aggregate=False),
        _tradeoff(rows, out / "fig3f_aggregate.png", aggregate=True),
    ]
