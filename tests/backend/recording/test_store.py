"""SQLite store: run records, events, batched telemetry, crash recovery, CSV export."""

from __future__ import annotations

import csv
import io
import sqlite3
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest

from backend.messages import EventKind, ExitStatus, Severity
from backend.recording.store import ProtocolTag, RunStart, Store
from backend.settings import REPO_ROOT
from planners.escape.types import EscapeCase
from tests.backend.fakes import telemetry_row
from tests.backend.support import fill_the_disk, space_comes_back, wait_until

START = RunStart({"alpha": 6.0}, {"rig": "sim"}, "0.1.0", [(1.0, 2.0)], [], "op@host")


def _get(store: Store, run_id: int) -> dict[str, Any]:
    run = store.get_run(run_id)
    assert run is not None
    return run


def test_wal_mode_and_run_lifecycle(tmp_path: Path) -> None:
    store = Store(tmp_path / "s.db")
    run_id = store.create_run(START)
    assert _get(store, run_id)["status"] == "running"
    store.end_run(run_id, ExitStatus.SUCCESS, "all targets reached")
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
        store.end_run(run_id, "done", "x")  # type: ignore[arg-type]  # not a status, on purpose
    store.close()


def test_telemetry_commits_in_batches(tmp_path: Path) -> None:
    store = Store(tmp_path / "s.db", batch_rows=10, flush_s=3600)
    run_id = store.create_run(START)
    reader = sqlite3.connect(tmp_path / "s.db")

    def committed() -> int:
        return int(reader.execute("SELECT COUNT(*) FROM telemetry").fetchone()[0])

    wait_until(lambda: reader.execute("SELECT COUNT(*) FROM runs").fetchone()[0], what="run")
    before = store._writer.transactions
    for seq in range(9):
        store.add_telemetry(run_id, telemetry_row(seq, float(seq), target_index=seq))
    store.add_telemetry(run_id, telemetry_row(9, 9.0, target_index=9))
    wait_until(lambda: committed() == 10, what="the batch")
    assert store._writer.transactions == before + 1  # ten rows, one transaction
    store.add_telemetry(run_id, telemetry_row(10, 10.0, target_index=10))
    store.end_run(run_id, ExitStatus.ABORT, "operator stop")  # commits the rows queued before it
    assert _get(store, run_id)["n_frames"] == 11 and committed() == 11
    store.close()


CRASH = """
import os, sys
from dataclasses import replace
from pathlib import Path
from backend.messages import EventKind, Severity
from backend.recording.store import ProtocolTag, RunStart, Store
from tests.backend.fakes import telemetry_row
store = Store(Path(sys.argv[1]), batch_rows=5)
run_id = store.create_run(RunStart({}, {}, "0", [], []))
for seq in range(12):
    store.add_telemetry(run_id, telemetry_row(seq, 1000.0 + seq, target_index=seq))
store.add_event(run_id, EventKind.TARGET_REACHED, Severity.INFO, "t0")
assert store.sync(30)
os._exit(0)  # killed: no close(), the run is left 'running'
"""


def test_crash_leaves_run_failed_interrupted_with_data_ended_at_its_last_row(
    tmp_path: Path,
) -> None:
    db = tmp_path / "s.db"
    subprocess.run([sys.executable, "-c", CRASH, str(db)], check=True, cwd=REPO_ROOT, timeout=60)
    reopened = Store(db)
    assert reopened.recovered == [1]
    run = _get(reopened, 1)
    assert (run["status"], run["reason"], run["n_frames"]) == ("fail", "interrupted", 12)
    assert run["ended_at"] == 1011.0  # the last telemetry time, not the restart time
    assert [r.target_index for r in reopened.telemetry(1)] == list(range(12))
    assert [e.kind for e in reopened.events(1)] == ["target_reached", "run_interrupted"]
    reopened.close()
    again = Store(db)
    assert again.recovered == []
    assert again.add_event(None, EventKind.CONTROL, Severity.INFO, "x").id == 3  # ids go on
    again.close()


def test_writes_return_at_once_while_another_process_holds_the_write_lock(
    tmp_path: Path,
) -> None:
    store = Store(tmp_path / "s.db", batch_rows=5, flush_s=0.05)
    run_id = store.create_run(START)
    assert store.sync(10)
    blocker = sqlite3.connect(tmp_path / "s.db", timeout=0, isolation_level=None)
    blocker.execute("BEGIN EXCLUSIVE")
    try:
        t0 = time.perf_counter()
        ids = [
            store.add_event(run_id, EventKind.CONTROL, Severity.INFO, str(i)).id for i in range(5)
        ]
        for seq in range(100):
            store.add_telemetry(run_id, telemetry_row(seq, float(seq), target_index=seq))
        store.end_run(run_id, ExitStatus.ABORT, "operator stop")
        took = time.perf_counter() - t0
        wait_until(lambda: store.health.failures > 0, what="a failed commit")
        assert not store.health.ok and "locked" in str(store.health.reason)
        run = _get(store, run_id)  # the end and the frames are known while queued
        assert (run["status"], run["n_frames"]) == ("abort", 100)
    finally:
        blocker.execute("ROLLBACK")
        blocker.close()
    print(f"106 writes queued in {took * 1e3:.2f} ms with the database locked")
    assert took < 1.0  # generous: queued in memory, while one locked commit takes 200 ms
    assert ids == sorted(ids) and len(set(ids)) == 5
    assert store.sync(30) and store.health.ok and store.health.dropped == 0
    run = _get(store, run_id)
    assert (run["status"], run["n_frames"], run["recording"]) == ("abort", 100, "ok")
    assert [e.id for e in store.events(run_id)] == ids  # nothing lost while locked
    store.close()


def test_a_full_disk_degrades_the_recording_and_the_run_still_ends_cleanly(
    tmp_path: Path,
) -> None:
    store = Store(tmp_path / "s.db", batch_rows=5, flush_s=0.05, max_queue=50)
    run_id = store.create_run(START)
    for seq in range(10):
        store.add_telemetry(run_id, telemetry_row(seq, float(seq), target_index=seq))
    assert store.sync(10)
    fill_the_disk(store)
    for seq in range(10, 400):  # more than the queue holds: the newest are dropped
        store.add_telemetry(run_id, telemetry_row(seq, float(seq), stage_ms={"x" * 500: 0.0}))
    wait_until(lambda: store.health.failures > 0, what="a failed commit")
    assert not store.health.ok and "full" in str(store.health.reason)
    assert store.health.dropped > 0 and _get(store, run_id)["recording"] == "degraded"
    store.end_run(run_id, ExitStatus.ABORT, "operator stop")
    run = _get(store, run_id)  # while degraded, only the rows really filed count
    assert (run["status"], run["n_frames"]) == ("abort", 10)
    space_comes_back(store)
    assert store.sync(30) and store.health.ok
    run = _get(store, run_id)
    assert (run["status"], run["recording"]) == ("abort", "degraded")
    assert [r.seq for r in store.telemetry(run_id)][:10] == list(range(10))  # before the fault
    store.close()
    reopened = Store(tmp_path / "s.db")
    assert reopened.recovered == [] and _get(reopened, run_id)["recording"] == "degraded"
    reopened.close()


def test_csv_flattens_nested_telemetry(tmp_path: Path) -> None:
    store = Store(tmp_path / "s.db")
    run_id = store.create_run(START)
    robot = {"x": 1.0, "y": 2.0, "vx": 0.5, "vy": 0.0}
    store.add_telemetry(run_id, telemetry_row(3, 1.5, robot=robot, target=(5, 6)))
    store.add_telemetry(run_id, telemetry_row(4, 1.54, mode="escape", stage_ms={"plan": 1.25}))
    rows = list(csv.DictReader(io.StringIO(store.telemetry_csv(run_id))))
    assert [r["seq"] for r in rows] == ["3", "4"] and rows[0]["t_capture [epoch s]"] == "1.5"
    keys = ("robot.x [px]", "robot.y [px]", "target.x [px]", "target.y [px]")
    assert [rows[0][k] for k in keys] == ["1.0", "2.0", "5.0", "6.0"]
    assert (rows[0]["mode"], rows[1]["mode"]) == ("idle", "escape")
    assert rows[1]["robot.x [px]"] == "" and rows[1]["target.x [px]"] == ""
    assert rows[1]["stage.plan [ms]"] == "1.25"
    assert rows[0]["v"] == "1" and "robot" not in rows[0] and "target" not in rows[0]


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
    assert store.sync(10)
    with sqlite3.connect(tmp_path / "s.db") as db:
        db.execute("UPDATE events SET kind='no_such_kind'")
    with pytest.raises(ValueError, match="no_such_kind"):
        store.events()


def test_a_segment_a_crash_left_open_is_unreadable_and_a_closed_one_finalised(
    tmp_path: Path,
) -> None:
    store = Store(tmp_path / "s.db")
    run_id = store.create_run(START)
    meta = {"first_seq": 0, "last_seq": 9, "n_frames": 10, "fps": 25.0, "width": 8, "height": 6}
    store.add_video_segment(run_id, 0, "/x/seg_00000.mp4", meta, "recording")
    store.add_video_segment(run_id, 0, "/x/seg_00000.mp4", meta, "finalised")
    store.add_video_segment(run_id, 1, "/x/seg_00001.mp4", meta, "recording")
    assert [s["status"] for s in store.video_segments(run_id)] == ["finalised", "recording"]
    with pytest.raises(ValueError, match="segment status"):
        store.add_video_segment(run_id, 2, "/x/seg_00002.mp4", meta, "playable")
    store._writer.close()  # killed: the run and its open segment are left as they were
    reopened = Store(tmp_path / "s.db")
    assert [s["status"] for s in reopened.video_segments(run_id)] == ["finalised", "unreadable"]
    reopened.close()


def test_a_filed_frame_comes_back_as_the_message_with_its_obstacles(tmp_path: Path) -> None:
    store = Store(tmp_path / "s.db")
    run_id = store.create_run(START)
    sent = telemetry_row(
        7, 12.5, run_id, mode="escape", case="case_ii", target=(3.0, 4.0), distance=5.0,
        command={"alpha": 0.5, "beta": 1.5708, "frequency": 35.0, "amplitude": 2.0},
        obstacles=[{"id": 2, "center": (9.0, 9.0), "radius": 4.0}], n_obstacles=1,
        stage_ms={"plan": 0.75},
    )  # fmt: skip
    store.add_telemetry(run_id, sent)
    (back,) = store.telemetry(run_id)
    assert back == sent and back.v == 1  # the obstacles too: the replay draws their zones
    assert back.obstacles[0].radius == 4.0 and back.case is EscapeCase.CASE_II
    assert store.telemetry_at(run_id, 7) == sent == store.telemetry_at(run_id, 99)
    assert store.telemetry_at(run_id, 6) is None  # nothing filed so early
    store.close()


def test_a_protocols_runs_are_tagged_and_an_old_database_gains_the_columns(
    tmp_path: Path,
) -> None:
    path = tmp_path / "old.db"
    old = sqlite3.connect(path)  # a database from before protocols: runs without the tags
    old.executescript(
        "CREATE TABLE runs (id INTEGER PRIMARY KEY AUTOINCREMENT, started_at REAL NOT NULL, "
        "ended_at REAL, status TEXT NOT NULL, reason TEXT, params TEXT NOT NULL, "
        "rig TEXT NOT NULL, software_version TEXT NOT NULL, targets TEXT NOT NULL, "
        "waypoints TEXT NOT NULL, operator TEXT, n_frames INTEGER NOT NULL DEFAULT 0);"
        "INSERT INTO runs (started_at, ended_at, status, params, rig, software_version, "
        "targets, waypoints) VALUES (1, 2, 'success', '{}', '{}', 'v', '[]', '[]');"
    )
    old.commit()
    old.close()
    store = Store(path)
    assert _get(store, 1)["protocol_id"] is None  # a hand-started run has no protocol
    tagged = [store.create_run(replace(START, protocol=ProtocolTag(7, k, r)))
              for k in range(2) for r in range(2)]  # fmt: skip
    store.create_run(START)
    runs = store.protocol_runs(7)
    assert [r["id"] for r in runs] == tagged
    assert [(r["protocol_trial"], r["protocol_repeat"]) for r in runs] == [
        (0, 0), (0, 1), (1, 0), (1, 1)
    ]  # fmt: skip
    assert store.protocol_runs(8) == []
    pid = store.new_protocol_id()
    store.save_protocol(pid, "p", "running", 1.0, '{"a": 1}')
    store.save_protocol(pid, "p", "completed", 1.0, '{"a": 2}')  # replaced, not added
    assert store.get_protocol(pid) == '{"a": 2}' and store.list_protocols() == ['{"a": 2}']
    store.close()
    reopened = Store(path)  # ids are never reused, and the tags were committed
    assert reopened.new_protocol_id() == pid + 1
    assert [r["protocol_trial"] for r in reopened.protocol_runs(7)] == [0, 0, 1, 1]
    reopened.close()
