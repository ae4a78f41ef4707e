"""A protocol's report (issue #20, results): per-attempt rows, the success rate of each trial
and of the protocol with its Wilson score interval, time to target and path length against
the plan; exported as CSV and Parquet, and drawn as a figure for a paper (SVG, PDF).

A repeat counts once, by its last attempt; repeats skipped or aborted are not trials of the
robot and are left out of the rates.  The path ratio is the robot's path over the
navigator's first plan per target (over the straight line through the targets when the
navigator made none), the measure of the paper's Fig. 7 comparisons.
"""

from __future__ import annotations

import csv
import io
import math
import warnings
from typing import TYPE_CHECKING, Any

from pydantic import BaseModel, ConfigDict

from backend.experiments.progress import FAILURES, Attempt, Outcome, ProtocolRecord
from backend.experiments.spec import ProtocolSpec

if TYPE_CHECKING:
    from matplotlib.figure import Figure

#: z of the two-sided 95 % interval.
Z95 = 1.959963984540054
COLUMNS = (
    "protocol_id", "trial", "trial_name", "repeat", "attempt", "run_id", "outcome", "reason",
    "counted", "duration_s", "collisions", "path_px", "plan_px", "straight_px",
    "path_ratio", "flow_ul_min", "controller",
)  # fmt: skip


def wilson(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """The Wilson score interval of a proportion (successes of n; (0, 1) when n = 0)."""
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z / denom * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    low = 0.0 if successes == 0 else max(0.0, centre - half)  # exact at the ends
    high = 1.0 if successes == n else min(1.0, centre + half)
    return low, high


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid")


class Rate(_Model):
    """Successes of the counted repeats, the rate and its 95 % Wilson interval; the mean
    time to target of the successes [s] (camera clock) and the mean path ratio (None: no
    such repeat)."""

    successes: int
    n: int
    rate: float | None
    ci_low: float
    ci_high: float
    time_to_target_s: float | None
    path_ratio: float | None


class TrialSummary(Rate):
    trial: int
    name: str | None


class Report(_Model):
    """A protocol's report: its progress, every attempt as a row (:data:`COLUMNS`), each
    trial's summary and the protocol's."""

    protocol_id: int
    name: str
    state: str
    rows: list[dict[str, str | int | float | bool | None]]
    trials: list[TrialSummary]
    overall: Rate


def path_ratio(a: Attempt) -> float | None:
    reference = a.plan_px or a.straight_px
    if a.path_px is None or not reference:
        return None
    return round(a.path_px / reference, 4)


def build_report(record: ProtocolRecord) -> Report:
    """The report of a protocol of trials (TypeError for a characterisation's:
    :func:`backend.experiments.sweep_report.report_of` answers for both)."""
    spec, progress = record.spec, record.progress
    if not isinstance(spec, ProtocolSpec):
        raise TypeError(f"protocol {progress.id} is a {spec.kind} characterisation")
    last = {(a.trial, a.repeat): a for a in progress.attempts}
    rows = []
    for a in progress.attempts:
        trial = spec.trials[a.trial]
        counted = last[(a.trial, a.repeat)] is a and _counted(a)
        rows.append({
            "protocol_id": progress.id, "trial": a.trial, "trial_name": trial.name,
            "repeat": a.repeat, "attempt": a.attempt, "run_id": a.run_id,
            "outcome": str(a.outcome), "reason": a.reason, "counted": counted,
            "duration_s": a.duration_s, "collisions": a.collisions,
            "path_px": a.path_px, "plan_px": a.plan_px, "straight_px": a.straight_px,
            "path_ratio": path_ratio(a), "flow_ul_min": trial.flow_ul_min,
            "controller": None if trial.controller is None else str(trial.controller),
        })  # fmt: skip
    finals = [a for a in last.values() if _counted(a)]
    trials = [
        TrialSummary(trial=k, name=t.name, **_rate([a for a in finals if a.trial == k]))
        for k, t in enumerate(spec.trials)
    ]
    return Report(
        protocol_id=progress.id, name=progress.name, state=str(progress.state), rows=rows,
        trials=trials, overall=Rate(**_rate(finals)),
    )  # fmt: skip


def _counted(a: Attempt) -> bool:
    return a.outcome is Outcome.SUCCESS or a.outcome in FAILURES


def _rate(finals: list[Attempt]) -> dict[str, Any]:
    wins = [a for a in finals if a.outcome is Outcome.SUCCESS]
    low, high = wilson(len(wins), len(finals))
    times = [a.duration_s for a in wins if a.duration_s is not None]
    ratios = [r for r in (path_ratio(a) for a in wins) if r is not None]
    return {
        "successes": len(wins), "n": len(finals),
        "rate": round(len(wins) / len(finals), 4) if finals else None,
        "ci_low": round(low, 4), "ci_high": round(high, 4),
        "time_to_target_s": round(sum(times) / len(times), 3) if times else None,
        "path_ratio": round(sum(ratios) / len(ratios), 4) if ratios else None,
    }  # fmt: skip


def to_csv(report: Report) -> str:
    out = io.StringIO()
    writer = csv.DictWriter(out, COLUMNS, lineterminator="\n")
    writer.writeheader()
    for row in report.rows:
        writer.writerow({k: "" if v is None else v for k, v in row.items()})
    return out.getvalue()


def to_parquet(report: Report) -> bytes:
    """The rows as one Parquet table (pyarrow), typed by column."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    types = {"protocol_id": pa.int64(), "trial": pa.int64(), "repeat": pa.int64(),
             "attempt": pa.int64(), "run_id": pa.int64(), "collisions": pa.int64(),
             "counted": pa.bool_(), "trial_name": pa.string(), "outcome": pa.string(),
             "reason": pa.string(), "controller": pa.string()}  # fmt: skip
    schema = pa.schema([(c, types.get(c, pa.float64())) for c in COLUMNS])
    table = pa.Table.from_pylist(report.rows, schema=schema)
    sink = io.BytesIO()
    pq.write_table(table, sink)
    return sink.getvalue()


def figure(report: Report, fmt: str) -> bytes:
    """Two panels for a paper: each trial's success rate with its 95 % Wilson interval, and
    each counted repeat's time [s] (to target when filled; hollow: how long a failure ran);
    ``fmt`` is ``svg`` or ``pdf`` (any format matplotlib writes)."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.0, 2.8), layout="constrained")
    rate_ax, time_ax = fig.subplots(1, 2)
    labels = [t.name or f"trial {t.trial + 1}" for t in report.trials]  # from 1, as the dashboard
    xs = list(range(len(report.trials)))
    rates = [t.rate or 0.0 for t in report.trials]
    err = [[r - t.ci_low for r, t in zip(rates, report.trials, strict=True)],
           [t.ci_high - r for r, t in zip(rates, report.trials, strict=True)]]  # fmt: skip
    rate_ax.bar(xs, rates, color="0.7", yerr=err, capsize=3)
    rate_ax.set(ylim=(0, 1.05), ylabel="success rate", xticks=xs, xticklabels=labels)
    for row in report.rows:
        if not row["counted"] or row["duration_s"] is None:
            continue
        ok = row["outcome"] == Outcome.SUCCESS
        face = "tab:blue" if ok else "none"
        time_ax.scatter([row["trial"]], [row["duration_s"]], facecolors=face, edgecolors="tab:blue")
    time_ax.set(ylabel="time [s] (● reached, ○ failed)", xticks=xs, xticklabels=labels)
    fig.suptitle(f"protocol {report.protocol_id}: {report.name} ({report.overall.successes}"
                 f"/{report.overall.n} successes)", fontsize=9)  # fmt: skip
    return save(fig, fmt)


def save(fig: Figure, fmt: str, dpi: float = 100.0) -> bytes:
    """``fig`` in ``fmt``; a character the font lacks (in a protocol's name) is drawn as a
    box, not a warning."""
    out = io.BytesIO()
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", r"Glyph \d+ .* missing from font", UserWarning)
        fig.savefig(out, format=fmt, dpi=dpi, metadata={"Date": None} if fmt == "svg" else None)
    return out.getvalue()
