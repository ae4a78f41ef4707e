"""The loop never waits on I/O (issue: full disk, locked database): telemetry and events are
queued to the store's writer thread, a failing recording degrades and never stops the run,
and every run ends in a consistent state.  Driven with ``step_once()``: no thread to poll."""

from __future__ import annotations

import errno
import sqlite3
import time
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest

from backend.loop.status import ActionRejected
from backend.messages import RunState
from backend.recording.retention import DiskGuard
from backend.recording.store import Store
from tests.backend.fakes import RecordingObserver
from tests.backend.support import Stepped, fill_the_disk, space_comes_back, wait_until

FAR = [(390.0, 290.0)]  # a target the robot does not reach within a few frames


@pytest.fixture
def rig(tmp_path: Path) -> Iterator[Stepped]:
    s = Stepped(tmp_path, observer=RecordingObserver())
    yield s
    s.close()


def _start_forever(rig: Stepped) -> int:
    """A run that keeps transiting between two targets (``loop_targets``) until stopped."""
    rig.act(rig.runner.set_params(replace(rig.pipeline.params, loop_targets=True)))
    return rig.start([(150.0, 100.0), (70.0, 70.0)])


def _observer(rig: Stepped) -> RecordingObserver:
    observer = rig.runner.observer
    assert isinstance(observer, RecordingObserver)
    return observer


def _recording_events(rig: Stepped, what: str) -> list[Any]:
    return [e for e in _observer(rig).events if (e.data or {}).get("recording") == what]


def _run(rig: Stepped, run_id: int) -> dict[str, Any]:
    run = rig.store.get_run(run_id)
    assert run is not None
    return run


def test_a_held_write_lock_never_stalls_the_loop_and_loses_no_row(
    rig: Stepped, tmp_path: Path
) -> None:
    run_id = _start_forever(rig)
    rig.steps(5)
    assert rig.store.sync(10)
    blocker = sqlite3.connect(tmp_path / "db.sqlite3", timeout=0, isolation_level=None)
    blocker.execute("BEGIN EXCLUSIVE")  # as DB browsers and backup tools do
    worst, applied = 0.0, rig.coils.apply_count
    try:
        for _ in range(60):
            t0 = time.perf_counter()
            rig.runner.step_once()
            worst = max(worst, time.perf_counter() - t0)
        wait_until(lambda: rig.store.health.failures > 0, what="a commit refused by the lock")
        assert rig.runner.status.state == RunState.RUNNING
        assert rig.coils.apply_count == applied + 60  # driven every frame, on fresh vision
        assert not rig.store.health.ok and "locked" in str(rig.store.health.reason)
    finally:
        blocker.execute("ROLLBACK")
        blocker.close()
    print(f"slowest cycle with the database locked: {worst * 1e3:.1f} ms")
    assert worst < 1.0  # generous on a busy machine; before, a cycle waited 5 s, then failed
    rig.act(rig.runner.stop_run())
    assert rig.store.sync(30) and rig.store.health.ok
    run = _run(rig, run_id)
    assert (run["status"], run["recording"], run["n_frames"]) == ("abort", "ok", 1 + 5 + 60)


def test_a_full_disk_degrades_the_recording_once_and_the_run_goes_on(tmp_path: Path) -> None:
    store = Store(tmp_path / "db.sqlite3", batch_rows=10, flush_s=0.05, max_queue=50)
    rig = Stepped(tmp_path, store=store, observer=RecordingObserver())
    try:
        _full_disk(rig)
    finally:
        rig.close()


def _full_disk(rig: Stepped) -> None:
    run_id = _start_forever(rig)
    rig.steps(5)
    assert rig.store.sync(10)
    before = [r.seq for r in rig.store.telemetry(run_id)]
    fill_the_disk(rig.store)
    applied = rig.coils.apply_count
    for _ in range(40):
        rig.runner.step_once()
        if not rig.runner.status.recording_ok:
            break
    assert not rig.runner.status.recording_ok
    assert "full" in str(rig.runner.status.recording_error)
    rig.steps(100)  # 20/s of ERROR → recovered before; now the queue fills, then drops
    st = rig.runner.status
    assert (st.state, st.run_id, st.last_error) == (RunState.RUNNING, run_id, None)
    assert rig.coils.apply_count > applied + 100
    assert len(_recording_events(rig, "degraded")) == 1
    assert [k for k in _observer(rig).kinds() if k == "recovered"] == []
    rig.act(rig.runner.stop_run())
    assert rig.runner.status.run_id is None and rig.runner.status.state == RunState.IDLE
    assert _run(rig, run_id)["status"] == "abort"  # known at once, though not yet on disk
    rig.steps(20)  # idle frames: never filed under the run that ended
    space_comes_back(rig.store)
    assert rig.store.sync(30)
    rig.runner.step_once()
    assert rig.runner.status.recording_ok and len(_recording_events(rig, "ok")) == 1
    run = _run(rig, run_id)
    assert (run["status"], run["reason"], run["recording"]) == (
        "abort",
        "operator stop",
        "degraded",
    )
    rows = rig.store.telemetry(run_id)
    assert {r.state for r in rows} <= {"running", "stopping"}
    assert [r.seq for r in rows][: len(before)] == before  # every row before the fault
    assert rig.store.health.dropped > 0
    kinds = [e.kind for e in rig.store.events(run_id)]
    assert kinds.count("run_started") == 1 and kinds.count("run_stopped") == 1


def test_the_same_fault_again_and_again_is_one_event_not_a_flood(rig: Stepped) -> None:
    rig.steps(2)
    for _ in range(50):
        rig.pipeline.raise_next = OSError(errno.ENOSPC, "No space left on device")
        rig.runner.step_once()
    kinds = _observer(rig).kinds()
    assert kinds.count("loop_exception") == 1 and kinds.count("recovered") == 0
    assert rig.runner._safety._last_fault is not None
    assert rig.runner._safety._last_fault.backoff_s == 1.0  # the pause grew to its cap
    rig.runner.step_once()  # a good cycle ends the streak: one recovery, with the count
    recovered = [e for e in _observer(rig).events if e.kind == "recovered"]
    assert len(recovered) == 1 and "50 faults" in recovered[0].message
    assert rig.runner.status.state == RunState.IDLE


def test_recording_folders_that_cannot_be_made_start_the_run_degraded(rig: Stepped) -> None:
    _observer(rig).fail_on_run = PermissionError(errno.EACCES, "Permission denied")
    run_id = rig.start(FAR)  # the run starts: recording is not what keeps the coils safe
    assert rig.runner.status.state == RunState.RUNNING
    rig.steps(3)
    assert rig.coils.last_command.is_off is False
    assert not rig.runner.status.recording_ok and len(_recording_events(rig, "degraded")) == 1
    assert _recording_events(rig, "degraded")[0].kind == "recording_degraded"
    assert _run(rig, run_id)["recording"] == "degraded"
    assert [e.kind for e in _observer(rig).events].count("run_started") == 1


def test_a_disk_below_the_floor_refuses_the_run_before_the_coils_move(
    rig: Stepped, tmp_path: Path
) -> None:
    rig.store.disk_guard = DiskGuard(tmp_path, min_free_bytes=1e18, period_s=60)
    with pytest.raises(ActionRejected, match="below the .* GB floor"):
        rig.start(FAR)
    rig.steps(3)
    assert rig.runner.status.state == RunState.IDLE and rig.coils.apply_count == 0
