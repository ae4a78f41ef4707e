"""Field tests on an idle rig (issue #17): the command is clamped and held, the timer zeroes it
at its limit with no frame arriving, and the E-stop, a run or a stop end it at once; it is
refused while the E-stop is latched or a run is active."""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from backend.loop.field_test import MAX_FIELD_TEST_S, FieldTimer, clamped, describe
from backend.loop.status import MAX_AMPLITUDE_MT, MAX_FREQUENCY_HZ, ActionRejected
from backend.messages import EventKind
from backend.telemetry import CoilCurrents
from hardware.magnetics.helmholtz import HelmholtzRig
from hardware.protocols import FieldCommand
from tests.backend.fakes import RecordingObserver
from tests.backend.support import Stepped

ROLL = FieldCommand(math.radians(30), math.pi / 2, 10.0, 2.0)
LATE_S = 5.0  # the timer's zero later than this: it is stuck, not the machine busy


@pytest.fixture
def rig(tmp_path: Path) -> Iterator[Stepped]:
    s = Stepped(tmp_path)
    s.steps(1)
    yield s
    s.close()


def kinds(s: Stepped) -> list[EventKind]:
    s.store.flush()
    return [e.kind for e in s.store.recent_events(50)]


def test_a_field_is_held_then_zeroed_by_its_timer_with_no_frame_arriving(rig: Stepped) -> None:
    info = rig.act(rig.runner.start_field_test(ROLL, 0.3, "bench"))
    assert rig.coils.last_command == ROLL and rig.runner.status.coils_active
    assert rig.runner.field_test == info and info.until - info.started == pytest.approx(0.3)
    assert rig.runner.field_timer.expired.wait(LATE_S)  # no step: only the timer can zero
    assert rig.coils.last_command.is_off and not rig.runner.status.coils_active
    assert rig.runner.field_test is None
    assert kinds(rig)[-2:] == [EventKind.FIELD_TEST, EventKind.FIELD_TEST_ENDED]


def test_the_estop_a_run_or_a_stop_end_it_at_once(rig: Stepped) -> None:
    rig.act(rig.runner.start_field_test(ROLL, MAX_FIELD_TEST_S, "bench"))
    assert rig.runner.stop_field_test("bench") is not None
    assert rig.coils.last_command.is_off and rig.runner.field_test is None
    assert rig.runner.stop_field_test("bench") is None  # nothing left to stop

    rig.act(rig.runner.start_field_test(ROLL, MAX_FIELD_TEST_S, "bench"))
    rig.runner.estop("bench")
    assert rig.coils.last_command.is_off and rig.runner.field_test is None
    with pytest.raises(ActionRejected, match="E-stop"):
        rig.act(rig.runner.start_field_test(ROLL, 1.0, "bench"))
    rig.runner.clear_estop("bench")

    rig.act(rig.runner.start_field_test(ROLL, MAX_FIELD_TEST_S, "bench"))
    rig.start()  # a run takes the coils: the test ends first
    assert rig.runner.field_test is None
    with pytest.raises(ActionRejected, match="idle rig"):
        rig.act(rig.runner.start_field_test(ROLL, 1.0, "bench"))


def test_a_uniform_field_tests_one_axis_and_the_limits_clamp(rig: Stepped) -> None:
    wild = FieldCommand(0.0, math.pi / 2, 1e6, 1e6, (1e3, -1e3, 0.5))
    rig.act(rig.runner.start_field_test(wild, 1.0, "bench"))
    sent = rig.coils.last_command
    assert (sent.frequency, sent.amplitude) == (MAX_FREQUENCY_HZ, MAX_AMPLITUDE_MT)
    assert sent.uniform == (MAX_AMPLITUDE_MT, -MAX_AMPLITUDE_MT, 0.5)
    assert "uniform" in describe(sent) and "mT" in describe(sent)
    rig.runner.stop_field_test()
    with pytest.raises(ValueError, match="lasts"):
        FieldTimer(lambda why: None).start(ROLL, MAX_FIELD_TEST_S + 1, None)


finite = st.floats(allow_nan=True, allow_infinity=True)


@given(finite, finite, finite, finite, st.none() | st.tuples(finite, finite, finite))
def test_clamped_is_always_within_the_limits(
    alpha: float, beta: float, f: float, b0: float, uniform: tuple[float, float, float] | None
) -> None:
    out = clamped(FieldCommand(alpha, beta, f, b0, uniform))
    assert 0.0 <= out.frequency <= MAX_FREQUENCY_HZ and 0.0 <= out.amplitude <= MAX_AMPLITUDE_MT
    assert all(abs(b) <= MAX_AMPLITUDE_MT for b in out.uniform or ())
    values = (alpha, beta, f, b0, *(uniform or ()))
    assert out.is_off or all(math.isfinite(v) for v in values)


def test_the_telemetry_carries_the_coil_currents_of_the_field_held(tmp_path: Path) -> None:
    """The coil-current graph's data: each frame's peak current per pair [A] is the rig's
    coil model applied to the field the coils hold (a field test's too), zero once zeroed."""
    observer = RecordingObserver()
    s = Stepped(tmp_path, observer=observer)
    model = HelmholtzRig()
    s.runner.config = replace(s.runner.config, coil_currents=model.axis_currents)
    try:
        s.steps(1)
        assert observer.messages[-1].currents == CoilCurrents(x=0.0, y=0.0, z=0.0)
        s.act(s.runner.start_field_test(FieldCommand(uniform=(2.0, 0.0, 0.0)), 5.0, "bench"))
        s.steps(1)
        held = observer.messages[-1].currents
        assert held is not None
        assert held.x == pytest.approx(2.0 / model.mT_per_A[0], abs=1e-5)
        assert (held.y, held.z) == (0.0, 0.0)
        s.runner.stop_field_test("bench")
        s.steps(1)
        assert observer.messages[-1].currents == CoilCurrents(x=0.0, y=0.0, z=0.0)
    finally:
        s.close()
