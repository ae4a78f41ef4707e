"""NE1000Pump against a fake NE-1000 over an os.openpty pair: the handshake, setting a rate
(diameter, units, direction), a pump that stops answering or raises an alarm (a typed fault,
never a hang), and stopping."""

from __future__ import annotations

import math
from collections.abc import Iterator

import pytest

from hardware.protocols import Pump, PumpFault
from hardware.pumps.ne1000 import NE1000Pump, PumpTiming
from tests.hardware.pumps.fake_ne1000 import FakeNE1000

FAST = PumpTiming(reply_timeout=0.2)


@pytest.fixture
def fake() -> Iterator[FakeNE1000]:
    device = FakeNE1000()
    yield device
    device.unplug()


@pytest.fixture
def pump(fake: FakeNE1000) -> Iterator[NE1000Pump]:
    driver = NE1000Pump(fake.path, diameter_mm=4.78, timing=FAST)
    yield driver
    driver.close()


def test_handshake_identifies_the_pump_and_sets_the_syringe(
    fake: FakeNE1000, pump: NE1000Pump
) -> None:
    _: Pump = pump  # the driver is a Pump (mypy strict checks it)
    assert (pump.identity.model, pump.identity.firmware) == (1000, "3.928")
    with fake.lock:
        assert fake.state.commands == ["VER", "STP", "DIA4.780", "VOL0"]
        assert fake.state.diameter_mm == pytest.approx(4.78)
    status = pump.status()
    assert status.ok and not status.running and status.rate_ul_min == 0.0


def test_handshake_survives_a_dropped_first_command_and_a_reset_alarm(fake: FakeNE1000) -> None:
    fake.drop_first = True  # the pump ignores the first command after power-up ...
    fake.alarm = "R"  # ... and then reports that it was reset
    pump = NE1000Pump(fake.path, diameter_mm=14.43, timing=FAST)
    try:
        assert pump.identity.model == 1000
        with fake.lock:
            assert fake.state.commands[:3] == ["VER", "VER", "VER"]
            assert fake.state.diameter_mm == pytest.approx(14.43)
        assert pump.status().ok
    finally:
        pump.close()


def test_a_port_without_a_pump_is_a_clear_fault(fake: FakeNE1000) -> None:
    fake.silent = True
    with pytest.raises(PumpFault, match="no reply from NE-1000 pump 00 .* to VER"):
        NE1000Pump(fake.path, diameter_mm=4.78, timing=FAST)
    with pytest.raises(PumpFault, match="not an NE-series pump"):
        fake.silent, fake.banner = False, "HELLO"
        NE1000Pump(fake.path, diameter_mm=4.78, timing=FAST)


def test_setting_a_rate_runs_the_pump_in_its_units(fake: FakeNE1000, pump: NE1000Pump) -> None:
    pump.set_flow(4.8)
    with fake.lock:
        s = fake.state
        assert (s.rate, s.units, s.direction, s.prompt) == (4.8, "UM", "INF", "I")
        assert s.commands[-3:] == ["DIRINF", "RAT4.800UM", "RUN"]
    status = pump.status()
    assert status.ok and status.running and status.rate_ul_min == 4.8
    pump.set_flow(0.05)  # while pumping: a new rate at once (in µL/h: more digits), no stop
    with fake.lock:
        assert fake.state.commands[-1] == "RAT3.000UH"
        assert fake.state.flow_ul_min == pytest.approx(0.05)
    pump.set_flow(-2.5)  # turning round: stop, withdraw, run
    with fake.lock:
        assert fake.state.commands[-4:] == ["STP", "DIRWDR", "RAT2.500UM", "RUN"]
        assert fake.state.flow_ul_min == pytest.approx(-2.5)
    assert pump.status().rate_ul_min == -2.5


def test_a_rate_out_of_the_syringes_range_is_refused(fake: FakeNE1000, pump: NE1000Pump) -> None:
    with fake.lock:
        low, high = fake.state.rate_range()
    with pytest.raises(PumpFault, match=r"RAT .*\?OOR: command data out of range"):
        pump.set_flow(2 * high)
    with pytest.raises(PumpFault, match="finite"):
        pump.set_flow(math.nan)
    with fake.lock:
        assert fake.state.flow_ul_min == 0.0
    pump.set_flow(0.5 * high)
    with fake.lock:
        assert fake.state.flow_ul_min == pytest.approx(0.5 * high, rel=1e-3)


def test_a_pump_that_stops_answering_is_a_fault_not_a_hang(
    fake: FakeNE1000, pump: NE1000Pump
) -> None:
    pump.set_flow(4.8)
    fake.silent = True
    with pytest.raises(PumpFault, match="no reply from NE-1000 pump 00 .* to RAT"):
        pump.set_flow(6.0)
    with pytest.raises(PumpFault, match="no reply .* to STP"):
        pump.stop()
    status = pump.status()
    assert not status.ok and status.fault is not None and "no reply" in status.fault
    fake.silent = False
    assert pump.status().ok  # answering again


def test_an_alarm_is_a_fault_and_stops_the_pump(fake: FakeNE1000, pump: NE1000Pump) -> None:
    pump.set_flow(4.8)
    fake.alarm = "S"
    status = pump.status()
    assert not status.ok and status.fault is not None and "motor stalled" in status.fault
    assert not status.running
    after = pump.status()  # the alarm was acknowledged by its reply
    assert after.ok and not after.running


def test_stop_stops_and_close_stops_too(fake: FakeNE1000, pump: NE1000Pump) -> None:
    pump.set_flow(4.8)
    pump.stop()
    with fake.lock:
        assert fake.state.prompt == "S" and fake.state.flow_ul_min == 0.0
    status = pump.status()
    assert status.ok and not status.running and status.rate_ul_min == 0.0
    pump.set_flow(3.0)
    pump.close()
    with fake.lock:
        assert fake.state.prompt == "S"
    with pytest.raises(PumpFault, match="closed"):
        pump.set_flow(1.0)


def test_an_unplugged_pump_is_a_fault(fake: FakeNE1000, pump: NE1000Pump) -> None:
    fake.unplug()
    with pytest.raises(PumpFault):
        pump.set_flow(4.8)
    assert not pump.status().ok


def test_only_the_pump_at_its_address_answers() -> None:
    device = FakeNE1000(address=7)
    try:
        with pytest.raises(PumpFault, match="no reply from NE-1000 pump 03"):
            NE1000Pump(device.path, diameter_mm=4.78, address=3, timing=FAST)
        pump = NE1000Pump(device.path, diameter_mm=4.78, address=7, timing=FAST)
        try:
            pump.set_flow(1.0)
            with device.lock:
                assert device.state.flow_ul_min == 1.0
        finally:
            pump.close()
    finally:
        device.unplug()


def test_a_pump_left_running_is_stopped_before_its_syringe_is_set(fake: FakeNE1000) -> None:
    with fake.lock:
        fake.state.prompt = "I"  # running a program started on the keypad
    pump = NE1000Pump(fake.path, diameter_mm=9.0, timing=FAST)
    try:
        with fake.lock:
            assert fake.state.commands[:4] == ["VER", "STP", "STP", "DIA9.000"]
            assert fake.state.prompt == "S" and fake.state.diameter_mm == 9.0
    finally:
        pump.close()


def test_a_closed_driver_never_opens_the_port_again(fake: FakeNE1000, pump: NE1000Pump) -> None:
    pump.close()
    with fake.lock:
        sent = len(fake.state.commands)
    status = pump.status()
    assert not status.ok and status.fault is not None and "closed" in status.fault
    with pytest.raises(PumpFault, match="closed"):
        pump.stop()
    with fake.lock:
        assert len(fake.state.commands) == sent
