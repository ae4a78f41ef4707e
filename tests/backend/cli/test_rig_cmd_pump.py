"""``parkour rig check`` shakes hands with the ``[pump]`` (a fake NE-1000 over a pty) and says
when it cannot."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from backend.cli.main import main
from tests.hardware.pumps.fake_ne1000 import FakeNE1000

NO_BOARD = '[serial]\nport = "/dev/no-such-board"\nboot_wait_s = 0.0\nhandshake_timeout_s = 0.2\n'


@pytest.fixture
def fake() -> Iterator[FakeNE1000]:
    device = FakeNE1000(address=7)
    yield device
    device.unplug()


def check(tmp_path: Path, pump: str, capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    config = tmp_path / "rig.toml"
    config.write_text(NO_BOARD + pump)
    code = main(["rig", "check", "--config", str(config), "--no-camera"])
    return code, capsys.readouterr().out


def test_rig_check_reports_the_pump(
    fake: FakeNE1000, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pump = f'[pump]\nport = "{fake.path}"\naddress = 7\nsyringe_diameter_mm = 14.43\n'
    code, out = check(tmp_path, pump, capsys)
    assert code == 1  # no coil board here
    assert f"syringe pump (ne1000 on {fake.path}, address 7):" in out
    assert "ok: NE1000V3.928, syringe 14.43 mm inside diameter, stopped" in out
    with fake.lock:
        assert fake.state.diameter_mm == pytest.approx(14.43) and fake.state.prompt == "S"


def test_rig_check_says_when_the_pump_does_not_answer(
    fake: FakeNE1000, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pump = f'[pump]\nport = "{fake.path}"\naddress = 3\nreply_timeout_s = 0.1\n'  # wrong address
    code, out = check(tmp_path, pump, capsys)
    assert code == 1
    assert "FAILED: no reply from NE-1000 pump 03" in out
