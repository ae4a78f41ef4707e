"""Outputs of ``parkour bench planners``: CSV, Markdown summary and Fig. 3-style PNGs.

Figures (paper Fig. 3): (A) example paths in one arena, (B) the six arenas with the exact
optimum, (C) path length per run, (D) time per run on a log scale, (E) mean length versus
mean time, (F) aggregate over all arenas.  Lengths [px], times [ms].
"""

from __future__ import annotations

import csv
import statistics
from collections import defaultdict
from pathlib import Path
from typing import Any

CSV_KEYS = (
    "arena",
    "obstacles",
    "method",
    "run",
    "length",
    "elapsed_ms",
    "valid",
    "ratio_to_optimal",
    "status",
)


def _groups(rows: list[dict[str, Any]]) -> dict[tuple[int, str], list[dict[str, Any]]]:
    groups: dict[tuple[int, str], list[dict[str, Any]]] = defaultdict(list)
    for r in rows:
        groups[(r["obstacles"], r["method"])].append(r)
    return groups


def _methods(rows: list[dict[str, Any]]) -> list[str]:
    return list(dict.fromkeys(r["method"] for r in rows))


def _summary(group: list[dict[str, Any]]) -> dict[str, Any]:
    lengths = [r["length"] for r in group if r["valid"]]
    ratios = [r["ratio_to_optimal"] for r in group if r["valid"]]
    times = [r["elapsed_ms"] for r in group]
    return {
        "valid": f"{len(lengths)}/{len(group)}",
        "mean_length": statistics.fmean(lengths) if lengths else float("nan"),
        "std_length": statistics.pstdev(lengths) if lengths else float("nan"),
        "mean_ratio": statistics.fmean(ratios) if ratios else float("nan"),
        "median_ms": statistics.median(times),
        "mean_ms": statistics.fmean(times),
    }


def markdown_table(rows: list[dict[str, Any]]) -> str:
    """One line per (arena, method): validity, length mean ± std, ratio, times."""
    head = (
        "| obstacles | method | valid | length mean ± std [px] | ratio to optimal "
        "| median [ms] | mean [ms] |\n|---:|:---|:---:|---:|---:|---:|---:|"
    )
    lines = [head]
    for (count, method), group in _groups(rows).items():
        s = _summary(group)
        lines.append(
            f"| {count} | {method} | {s['valid']} | {s['mean_length']:.1f} ± "
            f"{s['std_length']:.1f} | {s['mean_ratio']:.4f} | {s['median_ms']:.3g} "
            f"| {s['mean_ms']:.3g} |"
        )
    return "\n".join(lines)


def aggregate_table(rows: list[dict[str, Any]]) -> str:
    """Per method over all arenas (paper Fig. 3F)."""
    lines = [
        "| method | valid | mean ratio to optimal | worst ratio | median [ms] |",
        "|:---|:---:|---:|---:|---:|",
    ]
    for method in _methods(rows):
        group = [r for r in rows if r["method"] == method]
        ratios = [r["ratio_to_optimal"] for r in group if r["valid"]]
        s = _summary(group)
        worst = max(ratios) if ratios else float("nan")
        lines.append(
            f"| {method} | {s['valid']} | {s['mean_ratio']:.4f} | {worst:.4f} "
            f"| {s['median_ms']:.3g} |"
        )
    return "\n".join(lines)


def write_csv(rows: list[dict[str, Any]], path: Path) -> Path:
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=CSV_KEYS, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)
    return path


def write_markdown(rows: list[dict[str, Any]], path: Path) -> Path:
    text = (
        "# Global planner benchmark (paper Fig. 3)\n\n"
        "Lengths [px] of valid paths; ratio = length / exact optimum (`optimal`);"
        " times are wall-clock [ms] per planning call.\n\n## Per arena\n\n"
        f"{markdown_table(rows)}\n\n## Aggregate over arenas\n\n{aggregate_table(rows)}\n"
    )
    path.write_text(text)
    return path


def write_all(rows: list[dict[str, Any]], problems: dict[int, Any], out: Path) -> list[Path]:
    """CSV, Markdown and the six PNG figures; returns the written paths."""
    from benchmarks import _planners_figures as figures

    paths = [write_csv(rows, out / "runs.csv"), write_markdown(rows, out / "report.md")]
    return paths + figures.write_figures(rows, problems, out)
