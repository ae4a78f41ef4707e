"""The rig config's optional ``[pump]``: the example's NE-1000, validation, and opening the pump
(over a pty, against the fake NE-1000)."""

from __future__ import annotations

from pathlib import Path

import pytest
from pydantic import ValidationError

from hardware.pumps import NE1000Pump
from hardware.rig_config import EXAMPLE, PumpConfig, RigConfig, load_rig_config
from tests.hardware.pumps.fake_ne1000 import FakeNE1000


@pytest.fixture(autouse=True)
def _clean_env(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("PARKOUR_RIG_CONFIG", raising=False)


def test_the_example_has_the_papers_pump_and_chip() -> None:
    pump = load_rig_config(EXAMPLE).pump
    assert pump is not None and pump.kind == "ne1000" and pump.baudrate == 19200
    assert pump.channel_area_um2 == pytest.approx(1000 * 200)
    assert RigConfig().pump is None  # no section, no pump


def test_env_overrides_the_pump(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("PARKOUR_RIG_CONFIG", str(EXAMPLE))
    monkeypatch.setenv("PARKOUR_RIG_PUMP__PORT", "/dev/ttyUSB3")
    pump = load_rig_config().pump
    assert pump is not None and pump.port == "/dev/ttyUSB3" and pump.address == 0


@pytest.mark.parametrize(
    "bad",
    [{"address": 100}, {"syringe_diameter_mm": 0.0}, {"max_rate_ul_min": -1.0},
     {"kind": "harvard"}, {"flow": 3}],
)  # fmt: skip
def test_bad_pump_sections_are_refused(bad: dict[str, object], tmp_path: Path) -> None:
    with pytest.raises(ValidationError):
        PumpConfig.model_validate(bad)


def test_open_pump(tmp_path: Path) -> None:
    assert RigConfig().open_pump() is None
    with pytest.raises(ValueError, match="needs the simulated rig"):
        RigConfig(pump=PumpConfig(kind="sim")).open_pump()
    with pytest.raises(ValueError, match="port is required"):
        RigConfig(pump=PumpConfig()).open_pump()
    fake = FakeNE1000(address=2)
    try:
        cfg = RigConfig(pump=PumpConfig(port=fake.path, address=2, syringe_diameter_mm=14.43))
        pump = cfg.open_pump()
        assert isinstance(pump, NE1000Pump) and pump.identity.model == 1000
        pump.close()
        with fake.lock:
            assert fake.state.diameter_mm == pytest.approx(14.43)
    finally:
        fake.unplug()
