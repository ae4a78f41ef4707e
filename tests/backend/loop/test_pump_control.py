"""PumpControl: the pump on a thread of its own.  A rate is set there; the E-stop's stop is
queued without waiting on a pump that is busy or silent; a pump that stops answering is one
fault event (and its recovery one more); close stops it."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from backend.loop.pump_control import PumpControl
from backend.loop.status import ActionRejected
from backend.messages import Event, EventKind, Severity
from hardware.protocols import PumpFault, PumpStatus
from hardware.sim.pump import SimPump
from hardware.sim.scenes import flow_channel
from tests.backend.support import Bench, wait_until


class Events:
    """A RecordEvent that keeps what it is told."""

    def __init__(self) -> None:
        self.events: list[Event] = []

    def __call__(
        self, kind: EventKind, severity: Severity, message: str, client: str | None = None,
        **data: Any,
    ) -> Event:  # fmt: skip
        ev = Event(len(self.events), None, time.time(), kind, severity, message, client, data)
        self.events.append(ev)
        return ev

    def kinds(self) -> list[EventKind]:
        return [e.kind for e in self.events]


class GatedPump(SimPump):
    """A SimPump whose next ``set_flow`` blocks until the test opens the gate."""

    def __init__(self) -> None:
        super().__init__(flow_channel(0).world)
        self.in_set = threading.Event()
        self.gate = threading.Event()

    def set_flow(self, ul_per_min: float) -> None:
        if ul_per_min != 0.0:
            self.in_set.set()
            assert self.gate.wait(10)
        super().set_flow(ul_per_min)


@pytest.fixture
def parts() -> Iterator[tuple[PumpControl, SimPump, Events, dict[str, bool]]]:
    pump, events, latch = SimPump(flow_channel(0).world), Events(), {"estop": False}
    control = PumpControl(pump, events, lambda: latch["estop"], 2.0, pump.channel.area_um2,
                          poll_s=0.05)  # fmt: skip
    control.start()
    yield control, pump, events, latch
    control.close()


def test_a_rate_is_set_on_the_pump_thread(parts: Any) -> None:
    control, pump, _events, _latch = parts
    status = control.set_flow(1.2).result(5)
    assert status == PumpStatus(1.2, True) == control.status
    assert pump.status().rate_ul_min == 1.2
    assert control.mean_speed_um_s(1.2) == pytest.approx(pump.mean_speed_um_s)


def test_refusals(parts: Any) -> None:
    control, pump, _events, latch = parts
    for bad in (2.5, -2.5, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="outside ±2 µL/min"):
            control.set_flow(bad)
    latch["estop"] = True
    with pytest.raises(ActionRejected, match="E-stop"):
        control.set_flow(1.0)
    assert not pump.status().running


def test_the_estop_stop_never_waits_on_a_busy_pump() -> None:
    pump, events, latch = GatedPump(), Events(), {"estop": False}
    control = PumpControl(pump, events, lambda: latch["estop"], 5.0)
    control.start()
    try:
        pending = control.set_flow(1.0)
        assert pump.in_set.wait(5)  # the pump thread is inside set_flow, blocked
        queued = control.set_flow(2.0)  # another rate waits behind it
        latch["estop"] = True
        control.stop_soon("E-stop")  # returns although the pump is busy
        assert not pump.gate.is_set() and not pending.done()
        pump.gate.set()
        assert pending.result(5).rate_ul_min == 1.0  # in flight before the E-stop ...
        with pytest.raises(ActionRejected, match="E-stop"):
            queued.result(5)  # ... but nothing queued runs after it
        wait_until(lambda: EventKind.PUMP_STOPPED in events.kinds(), what="pump stopped")
        assert not pump.status().running and pump.stop_count == 1
        stopped = events.events[events.kinds().index(EventKind.PUMP_STOPPED)]
        assert stopped.severity is Severity.WARNING and stopped.message == "pump stopped on E-stop"
    finally:
        control.close()


def test_a_pump_that_stops_answering_is_one_fault_then_one_recovery(parts: Any) -> None:
    control, pump, events, _latch = parts
    seen: list[PumpStatus] = []
    control.subscribe(seen.append)
    control.set_flow(1.0).result(5)
    pump.dead = True  # found by the idle poll, with no request
    wait_until(lambda: not control.status.ok, what="the fault")
    with pytest.raises(PumpFault, match="no reply"):
        control.set_flow(0.5).result(5)
    pump.dead = False
    wait_until(lambda: control.status.ok, what="the recovery")
    assert events.kinds().count(EventKind.PUMP_FAULT) == 1
    assert events.kinds().count(EventKind.PUMP_RECOVERED) == 1
    fault = events.events[events.kinds().index(EventKind.PUMP_FAULT)]
    assert fault.severity is Severity.ERROR and "no reply" in fault.message
    assert [s.ok for s in seen] == [False, True]


def test_close_stops_the_pump(parts: Any) -> None:
    control, pump, events, _latch = parts
    control.set_flow(1.5).result(5)
    control.close()
    assert not pump.status().running
    last = events.events[-1]
    assert last.kind is EventKind.PUMP_STOPPED and "shutdown" in last.message
    with pytest.raises(ActionRejected, match="shut down"):
        control.set_flow(1.0)


def test_the_runners_estop_stops_the_pump(tmp_path: Path) -> None:
    bench = Bench(tmp_path)
    pump, events = SimPump(flow_channel(0).world), Events()
    control = PumpControl(pump, events, lambda: bench.runner.status.estop, 5.0)
    bench.runner.add_estop_hook(control.stop_soon)
    control.start()
    try:
        control.set_flow(1.0).result(5)
        bench.runner.estop("tester")
        assert bench.runner.status.estop
        wait_until(lambda: not pump.status().running, what="the pump to stop")
        with pytest.raises(ActionRejected, match="E-stop"):
            control.set_flow(1.0)
    finally:
        control.close()
        bench.close()
