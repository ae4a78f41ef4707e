"""``parkour rig check`` / ``parkour rig field`` against the firmware's host build over a pty."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from backend.cli.main import main
from hardware.coils.arduino import ArduinoCoils
from hardware.coils.wire import StatusFlag
from tests.hardware.coils.test_arduino_pty import FAST, SimBoard, host_sim  # noqa: F401

REPO = Path(__file__).resolve().parents[3]


@pytest.fixture
def board(host_sim: Path) -> Iterator[SimBoard]:  # noqa: F811
    b = SimBoard(host_sim)
    b.plug()
    yield b
    b.unplug()


@pytest.fixture
def rig_toml(tmp_path: Path) -> Path:
    path = tmp_path / "rig.toml"
    path.write_text("[serial]\nboot_wait_s = 0.0\nhandshake_timeout_s = 3.0\n")
    return path


def firmware_state(board: SimBoard) -> StatusFlag:
    coils = ArduinoCoils(board.resolve, timing=FAST)
    try:
        return coils.status().flags
    finally:
        coils.close()


def test_rig_check_handshakes_and_prints_calibration(
    board: SimBoard, rig_toml: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(["rig", "check", "--config", str(rig_toml), "--port", board.path, "--no-camera",
                 "--watchdog"])  # fmt: skip
    out = capsys.readouterr().out
    assert code == 0, out
    assert "serial ports:" in out and "cameras:" in out
    assert "handshake ok" in out and "protocol v1, 3 coils" in out
    assert "watchdog test: fired" in out
    assert "12.7268 mT/A" in out and "5.0892 mT/A" in out and "2.9758 mT/A" in out


def test_rig_check_fails_without_a_board(
    rig_toml: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    missing = tmp_path / "ttyNONE"
    toml = rig_toml.read_text().replace("3.0", "0.2")
    rig_toml.write_text(toml)
    code = main(["rig", "check", "--config", str(rig_toml), "--port", str(missing), "--no-camera"])
    assert code == 1
    assert "FAILED" in capsys.readouterr().out


def test_rig_field_runs_and_ends_at_zero(
    board: SimBoard, rig_toml: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    args = ["rig", "field", "--config", str(rig_toml), "--port", board.path]
    code = main([*args, "--alpha", "30", "--freq", "20", "--amplitude", "1.5", "--seconds", "0.6"])
    out = capsys.readouterr().out
    assert code == 0, out
    assert "|B| = 1.500 mT" in out
    assert out.rstrip().endswith("coils at zero")
    time.sleep(0.3)  # past the watchdog period: a zeroed board has nothing to trip
    flags = firmware_state(board)
    assert not flags & StatusFlag.ACTIVE and not flags & StatusFlag.WATCHDOG


def test_rig_field_ends_at_zero_on_ctrl_c(board: SimBoard, rig_toml: Path) -> None:
    cmd = [sys.executable, "-m", "backend.cli.main", "rig", "field", "--config", str(rig_toml),
           "--port", board.path, "--alpha", "0", "--freq", "10", "--amplitude", "1",
           "--seconds", "20"]  # fmt: skip
    proc = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})  # fmt: skip
    assert proc.stdout is not None
    first = proc.stdout.readline()  # the first status line: the field is on
    assert "|B| = 1.000 mT" in first, first
    proc.send_signal(signal.SIGINT)
    try:
        out, _ = proc.communicate(timeout=20)
    finally:
        proc.kill()  # no-op once it exited; never leaves a process behind on failure
        proc.wait()
    assert proc.returncode == 130, out
    assert "coils at zero" in out
    flags = firmware_state(board)
    assert not flags & StatusFlag.ACTIVE and not flags & StatusFlag.WATCHDOG


def test_rig_field_rejects_bad_input(capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["rig", "field", "--alpha", "0", "--freq", "-1", "--amplitude", "1"])
    assert code == 2
    assert "--freq" in capsys.readouterr().err
