"""The worker runner on the sim rig: runs, operator actions and every safety path."""

from __future__ import annotations

import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from backend.loop.status import ActionRejected
from backend.messages import RunState
from hardware.protocols import CameraTimeout, DeviceFault
from tests.backend.fakes import GOAL, START
from tests.backend.support import Bench, wait_until


@pytest.fixture
def bench(tmp_path: Path) -> Iterator[Bench]:
    b = Bench(tmp_path)
    yield b
    b.close()


def _run(bench: Bench, run_id: int) -> dict[str, Any]:
    run = bench.store.get_run(run_id)
    assert run is not None
    return run


def _ended(bench: Bench, run_id: int) -> dict[str, Any]:
    wait_until(lambda: _run(bench, run_id)["status"] != "running", 60, what="run end")
    assert bench.store.sync(30)  # the end is committed: n_frames counts every filed row
    return _run(bench, run_id)


def _coils_zeroed(bench: Bench, zeros_before: int) -> None:
    assert bench.coils.zero_count > zeros_before
    assert bench.coils.last_command.is_off
    assert bench.rig.world is not None
    assert bench.rig.world.robot.command.is_off


def test_live_view_streams_while_idle_and_coils_stay_off(bench: Bench) -> None:
    wait_until(lambda: bench.pipeline.processed >= 5, what="idle frames")
    assert bench.runner.status.state == RunState.IDLE
    assert bench.coils.apply_count == 0


def test_run_reaches_target_and_records_telemetry(bench: Bench) -> None:
    run_id = bench.start()
    run = _ended(bench, run_id)
    assert (run["status"], run["reason"]) == ("success", "all targets reached")
    rows = bench.store.telemetry(run_id)
    assert len(rows) == run["n_frames"] > 5
    last = rows[-1].distance
    assert last is not None and last <= bench.pipeline.params.arrival_radius
    assert {"pipeline", "coils", "oracle"} <= set(rows[0].stage_ms)
    assert bench.coils.apply_count > 0 and bench.coils.last_command.is_off
    assert run["targets"] == [list(GOAL)] and run["params"]["lost_robot_frames"] == 5


def test_actions_run_on_the_worker_thread_between_cycles(bench: Bench) -> None:
    name = bench.runner.submit(lambda: threading.current_thread().name).result(5)
    assert name == "runner"


def test_start_is_refused_without_robot_or_target(bench: Bench) -> None:
    with pytest.raises(ActionRejected, match="robot"):
        bench.runner.start_run().result(5)
    bench.runner.select_robot(*START).result(5)
    with pytest.raises(ActionRejected, match="target"):
        bench.runner.start_run().result(5)


def test_stop_zeroes_coils_and_aborts(bench: Bench) -> None:
    bench.arm([(390.0, 290.0)])
    run_id = bench.runner.start_run().result(5)
    wait_until(lambda: bench.coils.apply_count > 3, what="driving")
    zeros = bench.coils.zero_count
    bench.runner.stop_run().result(5)
    run = _ended(bench, run_id)
    assert (run["status"], run["reason"]) == ("abort", "operator stop")
    _coils_zeroed(bench, zeros)
    assert bench.runner.status.state == RunState.IDLE


def test_pause_zeroes_and_resume_drives_again(bench: Bench) -> None:
    bench.arm([(390.0, 290.0)])
    bench.runner.start_run().result(5)
    wait_until(lambda: bench.coils.apply_count > 2, what="driving")
    zeros = bench.coils.zero_count
    bench.runner.pause().result(5)
    assert bench.runner.status.state == RunState.PAUSED
    _coils_zeroed(bench, zeros)
    applied = bench.coils.apply_count
    bench.runner.submit(lambda: None).result(5)  # at least one more cycle
    assert bench.coils.apply_count == applied
    bench.runner.resume().result(5)
    wait_until(lambda: bench.coils.apply_count > applied, what="driving again")


def test_estop_latches_until_cleared(bench: Bench) -> None:
    run_id = bench.start()
    wait_until(lambda: bench.coils.apply_count > 2, what="driving")
    assert bench.runner.status.coils_active
    zeros = bench.coils.zero_count
    bench.runner.estop("tester")
    _coils_zeroed(bench, zeros)
    assert not bench.runner.status.coils_active
    run = _ended(bench, run_id)
    assert (run["status"], run["reason"]) == ("abort", "E-stop")
    with pytest.raises(ActionRejected, match="E-stop"):
        bench.runner.start_run().result(5)
    bench.runner.clear_estop("tester")
    assert bench.runner.start_run().result(5) > run_id
    kinds = [e.kind for e in bench.store.events()]
    assert "estop" in kinds and "estop_cleared" in kinds


def test_exception_in_loop_zeroes_fails_and_recovers(bench: Bench) -> None:
    run_id = bench.start()
    wait_until(lambda: bench.coils.apply_count > 2, what="driving")
    zeros = bench.coils.zero_count
    bench.pipeline.raise_next = RuntimeError("boom")
    run = _ended(bench, run_id)
    assert run["status"] == "fail" and "RuntimeError: boom" in run["reason"]
    _coils_zeroed(bench, zeros)
    wait_until(lambda: bench.runner.status.state == RunState.IDLE, what="recovery")
    seq = bench.runner.status.seq
    wait_until(lambda: bench.runner.status.seq > seq + 2, what="loop alive")
    assert "recovered" in [e.kind for e in bench.store.events()]


def test_robot_lost_for_more_than_n_frames_fails_the_run(bench: Bench) -> None:
    run_id = bench.start()
    wait_until(lambda: bench.coils.apply_count > 2, what="driving")
    zeros = bench.coils.zero_count
    bench.pipeline.hide_robot = True
    run = _ended(bench, run_id)
    assert (run["status"], run["reason"]) == ("fail", "robot lost for 6 frames")
    _coils_zeroed(bench, zeros)


@pytest.mark.parametrize(
    ("fault", "reason"),
    [(CameraTimeout("no frame"), "camera_timeout"), (DeviceFault("unplugged"), "camera_fault")],
)
def test_camera_faults_zero_and_fail(bench: Bench, fault: Exception, reason: str) -> None:
    run_id = bench.start()
    wait_until(lambda: bench.coils.apply_count > 2, what="driving")
    zeros = bench.coils.zero_count
    bench.camera.fail_with = fault
    run = _ended(bench, run_id)
    assert run["status"] == "fail" and run["reason"].startswith(reason)
    _coils_zeroed(bench, zeros)
    assert not bench.runner.status.camera_ok
    bench.camera.fail_with = None
    wait_until(lambda: bench.runner.status.camera_ok, what="camera recovery")


def test_serial_fault_fails_the_run_and_zeroes(bench: Bench) -> None:
    run_id = bench.start()
    wait_until(lambda: bench.coils.apply_count > 2, what="driving")
    zeros = bench.coils.zero_count
    bench.coils.fail_apply = True
    run = _ended(bench, run_id)
    assert run["status"] == "fail" and run["reason"].startswith("serial fault")
    _coils_zeroed(bench, zeros)
    assert not bench.runner.status.coils_ok


def test_stale_frames_never_drive_the_coils(bench: Bench) -> None:
    bench.arm([(390.0, 290.0)])
    bench.runner.start_run().result(5)
    wait_until(lambda: bench.coils.apply_count > 2, what="driving")
    bench.camera.delay_s = 1.0
    bench.runner.submit(lambda: None).result(5)
    applied, zeros = bench.coils.apply_count, bench.coils.zero_count
    seq = bench.runner.status.seq
    wait_until(lambda: bench.runner.status.seq > seq + 3, what="stale frames")
    assert bench.coils.apply_count == applied
    _coils_zeroed(bench, zeros)
    assert "stale_frame" in [e.kind for e in bench.store.events()]


def test_shutdown_zeroes_and_aborts_the_active_run(bench: Bench) -> None:
    bench.arm([(390.0, 290.0)])
    run_id = bench.runner.start_run().result(5)
    wait_until(lambda: bench.coils.apply_count > 2, what="driving")
    zeros = bench.coils.zero_count
    bench.runner.close()
    run = _run(bench, run_id)
    assert (run["status"], run["reason"]) == ("abort", "shutdown")
    _coils_zeroed(bench, zeros)
    assert not bench.runner.alive
    with pytest.raises(ActionRejected):
        bench.runner.start_run().result(5)


def test_loop_targets_mode_keeps_transiting(bench: Bench) -> None:
    from dataclasses import replace

    bench.runner.set_params(replace(bench.pipeline.params, loop_targets=True)).result(5)
    bench.arm([(150.0, 100.0), (70.0, 70.0)])
    run_id = bench.runner.start_run().result(5)

    def reached() -> int:
        return sum(e.kind == "target_reached" for e in bench.store.events(run_id))

    wait_until(lambda: reached() >= 3, timeout=20, what="three arrivals")
    assert _run(bench, run_id)["status"] == "running"
