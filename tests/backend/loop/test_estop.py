"""The E-stop latches and zeroes the coils before anything that can block (paper Fig. 1,
actuation): a command in flight, a failing event store, a locked database."""

from __future__ import annotations

import errno
import sqlite3
import threading
import time
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path
from typing import Any, NoReturn

import numpy as np
import pytest

from backend.loop.contract import StepOutput
from backend.loop.safety import ESTOP_LOCK_WAIT_S, SafetyPaths
from backend.loop.status import RunnerStatus
from backend.messages import Event, EventKind, Severity
from backend.telemetry import FrameTelemetry
from hardware.protocols import FieldCommand
from tests.backend.support import Bench, wait_until

DRIVE = FieldCommand.roll_toward(0.0, frequency=10.0, amplitude=1.0)


def unstored_event(
    kind: EventKind, severity: Severity, message: str, client: str | None = None, **data: Any
) -> Event:
    """A :class:`~backend.loop.safety.RecordEvent` that stores nothing (no run, id 0)."""
    return Event(0, None, time.time(), kind, severity, message, client, data or None)


class GatedCoils:
    """Coils whose next ``apply`` blocks until the test opens the gate; records every call."""

    def __init__(self) -> None:
        self.calls: list[str] = []
        self.in_apply = threading.Event()
        self.gate = threading.Event()

    def apply(self, command: FieldCommand) -> None:
        self.in_apply.set()
        assert self.gate.wait(10)
        self.calls.append("apply")

    def zero(self) -> None:
        self.calls.append("zero")

    def close(self) -> None:
        return None


@pytest.fixture
def bench(tmp_path: Path) -> Iterator[Bench]:
    b = Bench(tmp_path)
    yield b
    b.close()


def test_estop_during_a_command_in_flight_returns_and_the_sender_zeroes() -> None:
    coils = GatedCoils()
    status = [RunnerStatus()]

    def update(**changes: Any) -> None:
        status[0] = replace(status[0], **changes)

    safety = SafetyPaths(
        camera=None,  # type: ignore[arg-type]  # the camera is not used by drive()
        coils=coils,
        status=lambda: status[0],
        update=update,
        event=unstored_event,
        end_run=lambda *a, **k: None,
    )
    out = StepOutput(DRIVE, np.zeros((2, 2, 3), np.uint8), FrameTelemetry())
    sender = threading.Thread(target=safety.drive, args=(out, False))
    sender.start()
    assert coils.in_apply.wait(5)
    update(estop=True)
    t0 = time.perf_counter()
    safety.zero_now()
    waited = time.perf_counter() - t0
    assert waited < ESTOP_LOCK_WAIT_S + 1.0  # bounded: it never waits for the command itself
    assert coils.calls == []  # the command is still in flight
    coils.gate.set()
    sender.join(5)
    assert coils.calls == ["apply", "zero"]  # the sender saw the latch and zeroed at once


def test_estop_latches_and_zeroes_when_the_event_store_fails(bench: Bench) -> None:
    bench.start()
    wait_until(lambda: bench.coils.apply_count > 2, what="driving")

    def disk_full(
        run_id: int | None,
        kind: EventKind,
        severity: Severity,
        message: str,
        client: str | None = None,
        data: dict[str, Any] | None = None,
    ) -> NoReturn:
        raise OSError(errno.ENOSPC, "No space left on device")

    bench.store.add_event = disk_full  # type: ignore[method-assign]  # a failing store, on purpose
    bench.runner.estop("tester")
    assert bench.runner.status.estop
    assert bench.rig.world is not None
    assert bench.coils.last_command.is_off and bench.rig.world.robot.command.is_off


def test_estop_latches_while_another_process_holds_a_database_write_lock(bench: Bench) -> None:
    run_id = bench.start()
    wait_until(lambda: bench.coils.apply_count > 2, what="driving")
    blocker = sqlite3.connect(bench.store.path, timeout=0, isolation_level=None)
    blocker.execute("BEGIN EXCLUSIVE")
    try:
        pressed = threading.Thread(target=bench.runner.estop, args=("tester",), daemon=True)
        pressed.start()
        wait_until(lambda: bench.runner.status.estop, timeout=5, what="latch")
        assert bench.coils.last_command.is_off
    finally:
        blocker.execute("ROLLBACK")
        blocker.close()
    pressed.join(30)
    wait_until(lambda: bench.store.get_run(run_id)["status"] != "running", what="run end")  # type: ignore[index]
    kinds = [e.kind for e in bench.store.events()]
    assert "estop" in kinds
