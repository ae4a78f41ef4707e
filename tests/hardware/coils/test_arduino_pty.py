"""ArduinoCoils against the firmware core's host build (host-sim) over an os.openpty pair."""

from __future__ import annotations

import math
import os
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from hardware.coils.arduino import ArduinoCoils, LinkTiming
from hardware.coils.events import CoilEvent, EventKind
from hardware.coils.wire import FaultCode, StatusFlag
from hardware.magnetics.field import rotation_axis
from hardware.protocols import CoilDriver, DeviceFault, FieldCommand

FIRMWARE = Path(__file__).resolve().parents[3] / "hardware" / "firmware"
FAST = LinkTiming(
    boot_wait=0.0,
    handshake_timeout=3.0,
    hello_interval=0.1,
    heartbeat_hz=25.0,
    reply_timeout=0.5,
    backoff_initial=0.05,
    backoff_max=0.2,
)


@pytest.fixture(scope="session")
def host_sim() -> Path:
    subprocess.run(["make", "-s", "-C", str(FIRMWARE), "host-sim"], check=True)
    return FIRMWARE / "build" / "host-sim"


class SimBoard:
    """A virtual Mega: host-sim on the master side of a pty, the slave path is the 'port'."""

    def __init__(self, binary: Path) -> None:
        self.binary = binary
        self.proc: subprocess.Popen[bytes] | None = None
        self.master = self.slave = -1
        self.path = ""

    def plug(self) -> None:
        self.master, self.slave = os.openpty()
        self.path = os.ttyname(self.slave)
        self.proc = subprocess.Popen(
            [str(self.binary), "--fd", str(self.master), "--sense-currents"],
            pass_fds=(self.master,),
            stderr=subprocess.DEVNULL,
        )

    def unplug(self) -> None:
        if self.proc is not None:
            self.proc.terminate()
            self.proc.wait(timeout=5)
            self.proc = None
        for fd in (self.master, self.slave):
            if fd >= 0:
                os.close(fd)
        self.master = self.slave = -1
        self.path = ""

    def resolve(self) -> str:
        if not self.path:
            raise DeviceFault("no such port (board unplugged)")
        return self.path


class Recorder:
    def __init__(self) -> None:
        self.events: list[CoilEvent] = []
        self.cond = threading.Condition()

    def __call__(self, event: CoilEvent) -> None:
        with self.cond:
            self.events.append(event)
            self.cond.notify_all()

    def wait_for(
        self, kind: EventKind, fault: FaultCode | None = None, timeout: float = 3.0
    ) -> CoilEvent | None:
        def match() -> CoilEvent | None:
            for e in self.events:
                if e.kind is kind and (fault is None or e.fault is fault):
                    return e
            return None

        with self.cond:
            self.cond.wait_for(lambda: match() is not None, timeout)
            return match()


@pytest.fixture
def board(host_sim: Path) -> Iterator[SimBoard]:
    b = SimBoard(host_sim)
    b.plug()
    yield b
    b.unplug()


@pytest.fixture
def coils(board: SimBoard) -> Iterator[ArduinoCoils]:
    driver = ArduinoCoils(board.resolve, timing=FAST)
    yield driver
    driver.close()


def test_handshake_reports_the_banner(coils: ArduinoCoils) -> None:
    _: CoilDriver = coils  # the driver is a CoilDriver (mypy strict checks it)
    assert coils.connected
    ready = coils.ready
    assert ready is not None
    assert (ready.version, ready.coils, ready.watchdog_ms) == (1, 3, 200)
    assert ready.tick_hz >= 1000
    status = coils.status()
    assert not status.flags & StatusFlag.ACTIVE


def test_set_field_is_synthesised_by_the_firmware(coils: ArduinoCoils) -> None:
    cmd = FieldCommand(alpha=0.6, beta=1.2, frequency=20.0, amplitude=2.0)
    coils.apply(cmd)
    n = rotation_axis(cmd.alpha, cmd.beta)
    phases = set()
    for _ in range(5):
        s = coils.status()
        b = np.array(s.field)
        assert s.flags & StatusFlag.ACTIVE
        assert np.linalg.norm(b) == pytest.approx(2.0, rel=1e-4)
        assert abs(b @ n) < 1e-4
        np.testing.assert_allclose(s.currents, b / coils.rig.mT_per_A, rtol=2e-4)
        phases.add(round(float(b[2]), 3))
        time.sleep(0.011)
    assert len(phases) > 1  # the field rotates between samples
    coils.zero()
    s = coils.status()
    assert not s.flags & StatusFlag.ACTIVE and not any(s.field)


def test_host_clamps_before_sending(coils: ArduinoCoils) -> None:
    rec = Recorder()
    coils.subscribe(rec)
    coils.apply(FieldCommand.roll_toward(0.0, frequency=500.0, amplitude=80.0))
    assert rec.wait_for(EventKind.CLAMPED) is not None
    s = coils.status()
    assert np.linalg.norm(s.field) <= coils.rig.limits.max_field + 1e-4
    assert np.all(np.abs(s.currents) <= np.array(coils.rig.limits.max_current) + 1e-5)
    assert rec.wait_for(EventKind.FIRMWARE_FAULT, FaultCode.CLAMPED, timeout=0.3) is None


def test_estop_latches_until_cleared(coils: ArduinoCoils) -> None:
    rec = Recorder()
    coils.subscribe(rec)
    coils.apply(FieldCommand.roll_toward(1.0, 10.0, 1.0))
    coils.estop()
    assert rec.wait_for(EventKind.ESTOP) is not None
    with pytest.raises(DeviceFault, match="E-stop"):
        coils.apply(FieldCommand.roll_toward(1.0, 10.0, 1.0))
    assert coils.status().flags & StatusFlag.ESTOP
    coils.clear_estop()
    coils.apply(FieldCommand.roll_toward(1.0, 10.0, 1.0))
    assert coils.status().flags & StatusFlag.ACTIVE


def test_heartbeat_keeps_the_field_alive(coils: ArduinoCoils) -> None:
    coils.apply(FieldCommand.roll_toward(0.5, 10.0, 1.0))
    before = coils.heartbeats_sent
    time.sleep(0.8)  # four watchdog periods without any command
    assert coils.heartbeats_sent - before >= 8  # ≥ 10 Hz
    s = coils.status()
    assert s.flags & StatusFlag.ACTIVE and not s.flags & StatusFlag.WATCHDOG


def test_watchdog_fires_when_the_host_stalls(coils: ArduinoCoils) -> None:
    rec = Recorder()
    coils.subscribe(rec)
    coils.apply(FieldCommand.roll_toward(0.5, 10.0, 1.0))
    t0 = time.monotonic()
    coils.suspend_heartbeat(0.6)
    event = rec.wait_for(EventKind.FIRMWARE_FAULT, FaultCode.WATCHDOG, timeout=2.0)
    assert event is not None and event.is_fault
    assert 0.15 < event.t - t0 < 0.6
    s = coils.status()
    assert s.flags & StatusFlag.WATCHDOG and not s.flags & StatusFlag.ACTIVE
    assert not any(s.field)


def test_unplug_mid_run_reports_zeroes_and_reconnects(board: SimBoard, coils: ArduinoCoils) -> None:
    rec = Recorder()
    coils.subscribe(rec)
    stop = threading.Event()
    coils.subscribe(lambda e: stop.set() if e.is_fault else None)
    loop_errors: list[DeviceFault] = []

    def control_loop() -> None:  # a 25 Hz loop like the runner's: stop and zero on a fault
        k = 0
        while not stop.is_set():
            try:
                coils.apply(FieldCommand.roll_toward(0.1 * k, 20.0, 1.5))
            except DeviceFault as exc:
                loop_errors.append(exc)
                break
            k += 1
            time.sleep(0.04)
        with pytest.raises(DeviceFault):
            coils.zero()  # the board is gone: zero must raise, not hang

    loop = threading.Thread(target=control_loop)
    loop.start()
    time.sleep(0.3)
    board.unplug()
    assert rec.wait_for(EventKind.DISCONNECTED) is not None
    zero_attempt = rec.wait_for(EventKind.ZERO_FAILED) or rec.wait_for(EventKind.ZEROED)
    assert zero_attempt is not None
    loop.join(timeout=5)
    assert not loop.is_alive() and stop.is_set()
    assert not coils.connected
    with pytest.raises(DeviceFault):
        coils.apply(FieldCommand.roll_toward(0.0, 10.0, 1.0))

    time.sleep(0.3)  # the driver keeps retrying with backoff while unplugged
    assert rec.wait_for(EventKind.CONNECT_FAILED) is not None
    board.plug()
    assert coils.wait_connected(5.0)
    connected = [e for e in rec.events if e.kind is EventKind.CONNECTED]
    assert connected and connected[-1].t > zero_attempt.t
    coils.apply(FieldCommand.roll_toward(math.pi, 20.0, 1.0))
    assert coils.status().flags & StatusFlag.ACTIVE


def test_close_zeroes_and_refuses_further_commands(board: SimBoard) -> None:
    driver = ArduinoCoils(board.resolve, timing=FAST)
    driver.apply(FieldCommand.roll_toward(0.0, 10.0, 1.0))
    rec = Recorder()
    driver.subscribe(rec)
    driver.close()
    assert rec.wait_for(EventKind.ZEROED) is not None
    driver.close()  # idempotent
    with pytest.raises(DeviceFault):
        driver.apply(FieldCommand.roll_toward(0.0, 10.0, 1.0))


def test_missing_board_fails_cleanly() -> None:
    def nowhere() -> str:
        raise DeviceFault("no port")

    start = time.monotonic()
    with pytest.raises(DeviceFault, match="did not answer"):
        ArduinoCoils(nowhere, timing=FAST, connect_timeout=0.3)
    assert time.monotonic() - start < 3.0


def test_heartbeat_rate_below_10_hz_is_rejected() -> None:
    with pytest.raises(ValueError):
        LinkTiming(heartbeat_hz=5.0)


def test_garbage_on_the_live_link_in_both_directions(board: SimBoard, coils: ArduinoCoils) -> None:
    rec = Recorder()
    coils.subscribe(rec)
    rng = np.random.default_rng(7)
    noise = rng.integers(0, 256, 400, dtype=np.uint8).tobytes() + b"\xa5\x01\x02\x05zz"
    os.write(board.slave, noise)  # toward the firmware (the master side reads it)
    os.write(board.master, noise)  # toward the host
    coils.apply(FieldCommand.roll_toward(0.2, 15.0, 1.0))
    status = coils.status()
    assert status.flags & StatusFlag.ACTIVE
    assert np.linalg.norm(status.field) == pytest.approx(1.0, rel=1e-4)
    # The false header at the end swallowed part of the next real frame: the CRC failed and
    # both parsers resynchronised on the following start byte.
    assert status.crc_errors >= 1


EXIT_SCRIPT = """
import sys
from hardware.coils.arduino import ArduinoCoils, LinkTiming
from hardware.protocols import FieldCommand
coils = ArduinoCoils(sys.argv[1], timing=LinkTiming(boot_wait=0.0, hello_interval=0.1))
coils.apply(FieldCommand.roll_toward(0.0, 10.0, 1.0))
print("active" if coils.status().flags & 1 else "idle", flush=True)
# no close(): the atexit hook must zero the coils
"""


def test_interpreter_exit_zeroes_the_coils(board: SimBoard) -> None:
    proc = subprocess.run(
        [sys.executable, "-c", EXIT_SCRIPT, board.path],
        capture_output=True,
        text=True,
        timeout=30,
        cwd=Path(__file__).resolve().parents[3],
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "active"
    checker = ArduinoCoils(board.resolve, timing=FAST)
    try:
        flags = checker.status().flags
    finally:
        checker.close()
    # Zeroed by atexit: neither still running nor stopped by the watchdog.
    assert not flags & StatusFlag.ACTIVE and not flags & StatusFlag.WATCHDOG
