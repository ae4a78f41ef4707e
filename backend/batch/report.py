"""The sweep report: per configuration, collision-free arrival with its Wilson 95 % interval,
time to target and per-frame navigator time, as Markdown (``report.md``) and a plot
(``arrival.png``).

*Collision-free arrival* is the share of episodes that reached every target without touching
an obstacle or the wall (the paper's success measure, Fig. 6).  *Time to target* [frames] is
over the episodes that arrived: median and interquartile range.  *Per-frame time* [ms] is the
navigator's wall time per frame (planning + escape) pooled over every frame of every episode:
p50 and p99 to a bin of :data:`backend.batch.jobs.HIST_EDGES_MS` (≈ 12 %), max exactly.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from backend.batch.jobs import pooled_quantile
from backend.batch.spec import PARAM_NAMES

Z95 = 1.959963984540054


def wilson(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """The Wilson score interval of k successes in n trials (0, 1 for n = 0); it always
    holds k / n (rounding put the upper end of 30 in 30 a hair below 1)."""
    if n == 0:
        return 0.0, 1.0
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, min(p, centre - half)), min(1.0, max(p, centre + half))


@dataclass(frozen=True, slots=True)
class ConfigSummary:
    """One configuration's figures (see the module docstring)."""

    config_id: str
    params: dict[str, Any]
    episodes: int
    cfa: int  # collision-free arrivals
    arrivals: int
    ttt_median: float | None
    ttt_q1: float | None
    ttt_q3: float | None
    nav_p50: float
    nav_p99: float
    nav_max: float

    @property
    def cfa_rate(self) -> float:
        return self.cfa / self.episodes if self.episodes else 0.0

    @property
    def cfa_ci(self) -> tuple[float, float]:
        return wilson(self.cfa, self.episodes)


def summarise(rows: list[dict[str, Any]]) -> list[ConfigSummary]:
    """One summary per configuration, ordered by scenario, then best collision-free arrival
    (ties: shorter median time to target)."""
    groups: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for r in rows:
        groups[r["config_id"]].append(r)
    out = [_summary(cid, rs) for cid, rs in groups.items()]
    return sorted(out, key=lambda s: (s.params["scenario"], -s.cfa_rate, s.ttt_median or math.inf))


def _summary(cid: str, rows: list[dict[str, Any]]) -> ConfigSummary:
    ttt = np.array([r["frames_to_target"] for r in rows if r["reached"]], dtype=np.float64)
    hist = np.sum([np.asarray(r["nav_ms_hist"], dtype=np.int64) for r in rows], axis=0)
    q1, med, q3 = (float(x) for x in np.percentile(ttt, [25, 50, 75])) if len(ttt) else (None,) * 3
    return ConfigSummary(
        config_id=cid,
        params={k: rows[0][k] for k in ("scenario", "controller", *PARAM_NAMES)},
        episodes=len(rows),
        cfa=sum(bool(r["reached"] and r["collision_free"]) for r in rows),
        arrivals=sum(bool(r["reached"]) for r in rows),
        ttt_median=med,
        ttt_q1=q1,
        ttt_q3=q3,
        nav_p50=pooled_quantile(hist, 0.5),
        nav_p99=pooled_quantile(hist, 0.99),
        nav_max=max(float(r["nav_ms_max"]) for r in rows),
    )


def varying(summaries: list[ConfigSummary]) -> list[str]:
    """The parameters that differ between configurations (always scenario and controller)."""
    keys = [k for k in summaries[0].params] if summaries else []
    return [
        k
        for k in keys
        if k in ("scenario", "controller") or len({repr(s.params[k]) for s in summaries}) > 1
    ]


def markdown(name: str, summaries: list[ConfigSummary], wall_s: float | None = None) -> str:
    """The report's Markdown text."""
    keys = varying(summaries)
    fixed = {k: v for k, v in (summaries[0].params.items() if summaries else []) if k not in keys}
    episodes = sum(s.episodes for s in summaries)
    lines = [f"# Sweep {name}", ""]
    lines.append(
        f"{len(summaries)} configurations, {episodes} episodes"
        + (f", {wall_s:.1f} s wall time." if wall_s is not None else ".")
    )
    if fixed:
        lines += ["", "Held fixed: " + ", ".join(f"`{k}={_fmt(v, k)}`" for k, v in fixed.items())]
    head = [
        *keys,
        "n",
        "collision-free arrival [95 % CI]",
        "arrived",
        "time to target [frames] median (IQR)",
        "frame p50 [ms]",
        "frame p99 [ms]",
        "frame max [ms]",
        "config",
    ]
    lines += ["", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for s in summaries:
        lo, hi = s.cfa_ci
        ttt = "–" if s.ttt_median is None else f"{s.ttt_median:.0f} ({s.ttt_q1:.0f}–{s.ttt_q3:.0f})"
        cells = [_fmt(s.params[k], k) for k in keys] + [
            str(s.episodes),
            f"{s.cfa_rate:.3f} [{lo:.3f}, {hi:.3f}]",
            f"{s.arrivals / s.episodes:.3f}",
            ttt,
            f"{s.nav_p50:.3g}",
            f"{s.nav_p99:.3g}",
            f"{s.nav_max:.3g}",
            f"`{s.config_id}`",
        ]
        lines.append("| " + " | ".join(cells) + " |")
    lines += [
        "",
        "Collision-free arrival: reached every target with no obstacle or wall "
        "contact; Wilson score interval.  Frame time: navigator wall time per frame, "
        "pooled over every frame (p50/p99 to ≈ 12 %).",
        "",
    ]
    return "\n".join(lines)


#: What an absent (None) setting means, where it is not "none".
NONE_MEANS = {"plan_window": "all", "policy": "shipped"}


def _fmt(v: Any, key: str = "") -> str:
    if v is None:
        return NONE_MEANS.get(key, "none")
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


def plot(summaries: list[ConfigSummary], path: Path) -> None:
    """Collision-free arrival with its 95 % interval per configuration, one panel a scenario."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = [k for k in varying(summaries) if k != "scenario"]
    scenarios = sorted({s.params["scenario"] for s in summaries})
    height = max(
        2.5, 0.3 * max(sum(s.params["scenario"] == n for s in summaries) for n in scenarios)
    )
    fig, axes = plt.subplots(1, len(scenarios), figsize=(5 * len(scenarios), height), squeeze=False)
    for ax, scenario in zip(axes[0], scenarios, strict=True):
        mine = [s for s in summaries if s.params["scenario"] == scenario]
        y = np.arange(len(mine))
        rate = np.array([s.cfa_rate for s in mine])
        ci = np.array([s.cfa_ci for s in mine])
        ax.errorbar(rate, y, xerr=[rate - ci[:, 0], ci[:, 1] - rate], fmt="o", capsize=3)
        ax.set_yticks(
            y, [", ".join(f"{k}={_fmt(s.params[k], k)}" for k in keys) for s in mine], fontsize=7
        )
        ax.set_xlim(0, 1.02)
        ax.invert_yaxis()
        ax.set_xlabel("collision-free arrival (95 % Wilson CI)")
        ax.set_title(scenario)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_report(
    name: str,
    rows: list[dict[str, Any]],
    out: Path,
    wall_s: float | None = None,
    with_plot: bool = True,
    extra: Sequence[str] = (),
) -> Path:
    """``out/report.md`` (and ``out/arrival.png``), then the ``extra`` lines; returns the
    Markdown path."""
    summaries = summarise(rows)
    path = out / "report.md"
    out.mkdir(parents=True, exist_ok=True)
    text = markdown(name, summaries, wall_s)
    if with_plot and summaries:
        plot(summaries, out / "arrival.png")
        text += "\n![collision-free arrival per configuration](arrival.png)\n"
    if extra:
        text += "\n" + "\n".join(extra)
    path.write_text(text)
    return path
