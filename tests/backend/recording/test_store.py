"""SQLite store: run records, events, batched telemetry, crash recovery, CSV export."""

from __future__ import annotations

import csv
import io
import sqlite3
from pathlib import Path
from typing import Any

import pytest

from backend.messages import EventKind, Severity
from backend.recording.store import RunStart, Store

START = RunStart({"alpha": 6.0}, {"rig": "sim"}, "0.1.0", [(1.0, 2.0)], [], "op@host")


def _get(store: Store, run_id: int) -> dict[str, Any]:
    run = store.get_run(run_id)
    assert run is not None
    return run


def test_wal_mode_and_run_lifecycle(tmp_path: Path) -> None:
    store = Store(tmp_path / "s.db")
    run_id = store.create_run(START)
    assert _get(store, run_id)["status"] == "running"
    store.end_run(run_id, "success", "all targets reached")
    run = _get(store, run_id)
    assert (run["status"], run["reason"], run["params"]) == (
        "success",
        "all targets reached",
        {"alpha": 6.0},
    )
    assert run["ended_at"] >= run["started_at"] and run["software_version"] == "0.1.0"
    mode = sqlite3.connect(tmp_path / "s.db").execute("PRAGMA journal_mode").fetchone()[0]
    assert mode == "wal"
    with pytest.raises(ValueError, match="exit status"):
        store.end_run(run_id, "done", "x")
    store.close()


def test_telemetry_commits_in_batches(tmp_path: Path) -> None:
    store = Store(tmp_path / "s.db", batch_rows=10, flush_s=3600)
    run_id = store.create_run(START)
    reader = sqlite3.connect(tmp_path / "s.db")

    def committed() -> int:
        return reader.execute("SELECT COUNT(*) FROM telemetry").fetchone()[0]

    for seq in range(9):
        store.add_telemetry(run_id, seq, float(seq), {"d": seq})
    assert committed() == 0
    store.add_telemetry(run_id, 9, 9.0, {"d": 9})
    assert committed() == 10
    store.add_telemetry(run_id, 10, 10.0, {"d": 10})
    store.end_run(run_id, "abort", "operator stop")
    assert committed() == 11 and _get(store, run_id)["n_frames"] == 11
    store.close()


def test_crash_leaves_run_failed_interrupted_with_data(tmp_path: Path) -> None:
    store = Store(tmp_path / "s.db", batch_rows=5)
    run_id = store.create_run(START)
    for seq in range(12):
        store.add_telemetry(run_id, seq, float(seq), {"d": seq})
    store.add_event(run_id, EventKind.TARGET_REACHED, Severity.INFO, "t0")
    del store  # no close(): the process "died" with 2 rows still buffered
    reopened = Store(tmp_path / "s.db")
    assert reopened.recovered == [run_id]
    run = _get(reopened, run_id)
    assert (run["status"], run["reason"], run["n_frames"]) == ("fail", "interrupted", 10)
    assert [r["d"] for r in reopened.telemetry(run_id)] == list(range(10))
    kinds = [e.kind for e in reopened.events(run_id)]
    assert kinds == ["target_reached", "run_interrupted"]
    assert Store(tmp_path / "s.db").recovered == []


def test_csv_flattens_nested_telemetry(tmp_path: Path) -> None:
    store = Store(tmp_path / "s.db")
    run_id = store.create_run(START)
    store.add_telemetry(run_id, 3, 1.5, {"robot": {"x": 1.0, "y": 2.0}, "target": [5, 6]})
    store.add_telemetry(run_id, 4, 1.54, {"robot": {"x": 1.5, "y": 2.5}, "mode": "escape"})
    store.flush()
    rows = list(csv.DictReader(io.StringIO(store.telemetry_csv(run_id))))
    assert rows[0] == {
        "seq": "3", "t_capture": "1.5", "robot.x": "1.0", "robot.y": "2.0",
        "target.0": "5", "target.1": "6", "mode": "",
    }  # fmt: skip
    assert rows[1]["mode"] == "escape" and rows[1]["target.0"] == ""


def test_video_segments_and_listing(tmp_path: Path) -> None:
    store = Store(tmp_path / "s.db")
    a, b = store.create_run(START), store.create_run(START)
    meta = {"first_seq": 4, "last_seq": 9, "n_frames": 6, "fps": 25.0, "width": 8, "height": 6}
    store.add_video_segment(a, 0, "/x/seg_00000.mp4", meta)
    store.add_video_segment(a, 0, "/x/seg_00000.mp4", meta | {"last_seq": 20, "n_frames": 17})
    assert [s["last_seq"] for s in store.video_segments(a)] == [20]
    assert [r["id"] for r in store.list_runs()] == [b, a]
    assert [r["id"] for r in store.list_runs(limit=1, offset=1)] == [a]


def test_recent_events_pages_from_the_newest(tmp_path: Path) -> None:
    store = Store(tmp_path / "s.db")
    ids = [store.add_event(None, EventKind.CONTROL, Severity.INFO, str(i)).id for i in range(5)]
    assert [e.message for e in store.recent_events(limit=2)] == ["3", "4"]
    assert [e.id for e in store.recent_events(after_id=ids[2])] == ids[3:]


def test_an_unknown_event_kind_in_the_database_is_an_error_not_a_silent_string(
    tmp_path: Path,
) -> None:
    store = Store(tmp_path / "s.db")
    store.add_event(None, EventKind.CONTROL, Severity.INFO, "ok")
    with sqlite3.connect(tmp_path / "s.db") as db:
        db.execute("UPDATE events SET kind='no_such_kind'")
    with pytest.raises(ValueError, match="no_such_kind"):
        store.events()
