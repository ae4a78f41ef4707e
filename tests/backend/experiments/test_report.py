"""The protocol report: the Wilson interval, which repeats count, the path against the plan,
the ETA, and the CSV, Parquet and figure exports."""

from __future__ import annotations

import csv
import io
import time

import pyarrow.parquet as pq
import pytest
from hypothesis import given
from hypothesis import strategies as st

from backend.experiments import report as reports
from backend.experiments.progress import (
    Attempt,
    Current,
    Outcome,
    ProtocolProgress,
    ProtocolRecord,
    ProtocolState,
    estimate_eta,
)
from backend.experiments.spec import ProtocolSpec

SPEC = ProtocolSpec.model_validate({"name": "r", "trials": [
    {"name": "a", "targets": [[1, 1]], "repeats": 3, "rest_s": 2.0,
     "stop": {"time_limit_s": 30}},
    {"targets": [[1, 1]], "repeats": 2, "controller": "none", "flow_ul_min": 4.0},
]})  # fmt: skip


def attempt(trial: int, repeat: int, outcome: Outcome, n: int = 0, **kw: object) -> Attempt:
    return Attempt.model_validate(
        {"trial": trial, "repeat": repeat, "attempt": n, "outcome": outcome, "reason": "r", **kw}
    )


def record(attempts: list[Attempt], current: Current | None = None) -> ProtocolRecord:
    progress = ProtocolProgress(
        id=4, name="r", state=ProtocolState.COMPLETED, started_at=time.time(), n_trials=2,
        n_repeats=5, done=len(attempts), attempts=attempts, current=current,
    )  # fmt: skip
    return ProtocolRecord(spec=SPEC, progress=progress)


@pytest.mark.parametrize(
    ("k", "n", "low", "high"),
    [(15, 15, 0.7961, 1.0), (0, 2, 0.0, 0.6576), (7, 10, 0.3968, 0.8922), (0, 0, 0.0, 1.0)],
)
def test_wilson_matches_known_intervals(k: int, n: int, low: float, high: float) -> None:
    lo, hi = reports.wilson(k, n)
    assert (round(lo, 4), round(hi, 4)) == (low, high)


@given(n=st.integers(1, 10_000), data=st.data())
def test_wilson_holds_the_rate_inside_zero_and_one(n: int, data: st.DataObject) -> None:
    k = data.draw(st.integers(0, n))
    lo, hi = reports.wilson(k, n)
    assert 0.0 <= lo <= k / n <= hi <= 1.0
    if 0 < k < n:
        assert lo < k / n < hi


def test_a_repeat_counts_once_by_its_last_attempt_and_skips_are_left_out() -> None:
    rows = [
        attempt(0, 0, Outcome.SUCCESS, duration_s=10.0, path_px=120.0, plan_px=100.0),
        attempt(0, 1, Outcome.TIMEOUT),
        attempt(0, 1, Outcome.SUCCESS, n=1, duration_s=20.0, path_px=150.0, straight_px=100.0),
        attempt(0, 2, Outcome.SKIPPED),
        attempt(1, 0, Outcome.LOST),
        attempt(1, 1, Outcome.ABORTED),
    ]
    report = reports.build_report(record(rows))
    a, b = report.trials
    assert (a.successes, a.n, a.rate, a.time_to_target_s, a.path_ratio) == (2, 2, 1.0, 15.0, 1.35)
    assert (b.successes, b.n, b.rate, b.time_to_target_s) == (0, 1, 0.0, None)
    assert (report.overall.successes, report.overall.n) == (2, 3)
    assert [r["counted"] for r in report.rows] == [True, False, True, False, True, False]
    assert report.rows[0]["path_ratio"] == 1.2 and report.rows[2]["path_ratio"] == 1.5
    assert report.rows[4]["controller"] == "none" and report.rows[4]["flow_ul_min"] == 4.0
    parsed = list(csv.DictReader(io.StringIO(reports.to_csv(report))))
    assert tuple(parsed[0]) == reports.COLUMNS and parsed[1]["path_px"] == ""
    table = pq.read_table(io.BytesIO(reports.to_parquet(report)))
    assert table.column("outcome").to_pylist() == [str(r.outcome) for r in rows]
    assert table.schema.field("run_id").type == "int64"
    assert reports.figure(report, "svg").lstrip().startswith(b"<?xml")
    assert reports.figure(report, "pdf").startswith(b"%PDF")


def test_the_eta_counts_what_is_left_at_the_trials_own_pace() -> None:
    spec = SPEC
    nothing = record([]).progress
    assert estimate_eta(spec, nothing) == 3 * (30 + 2.0) + 2 * (60 + 0)
    done = [attempt(0, 0, Outcome.SUCCESS, duration_s=10.0)]
    cur = Current(trial=0, repeat=1, attempt=0, run_id=2, elapsed_s=4.0)
    # this repeat has 6 s left; one more of trial 0 at 10 + 2 s; trial 1 at the overall 10 s
    assert estimate_eta(spec, record(done, cur).progress) == 6.0 + 12.0 + 2 * 10.0
