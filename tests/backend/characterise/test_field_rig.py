"""The loop over a sweep's steps (shared by ``parkour characterise``, the speed wizard and the
characterisation protocols): the gate skips and ends steps, an interrupted step is zeroed and
the gate asked again, and the coils are at zero between steps and at the end, whatever
happened."""

from __future__ import annotations

from collections.abc import Callable

import pytest

from backend.characterise.field_rig import StepInterrupted, TrackedFrame, run_steps
from hardware.protocols import FieldCommand


class Rig:
    """A field rig that logs what it is told ("hold", "zero")."""

    def __init__(self) -> None:
        self.log: list[str] = []

    def hold(self, command: FieldCommand, frames: int) -> None:
        self.log.append("hold")

    def zero(self) -> None:
        self.log.append("zero")

    def next_frame(self) -> TrackedFrame:
        return TrackedFrame(0.0, (0.0, 0.0), 100)


class Gate:
    """Skips the steps in ``skip``; raises ``end`` before step ``end_at``."""

    def __init__(self, skip: frozenset[int] = frozenset(), end_at: int | None = None) -> None:
        self.skip, self.end_at = skip, end_at
        self.asked: list[int] = []
        self.done: list[tuple[int, str, str]] = []

    def before(self, step: int, label: str) -> bool:
        self.asked.append(step)
        if step == self.end_at:
            raise RuntimeError("aborted")
        return step not in self.skip

    def after(self, step: int, label: str, measured: str) -> None:
        self.done.append((step, label, measured))


def measure_with(rig: Rig, interrupt: frozenset[float] = frozenset()) -> Callable[[float], float]:
    """2 f for each step f, holding a field; the steps in ``interrupt`` are interrupted once."""
    pending = set(interrupt)

    def measure(f: float) -> float:
        rig.hold(FieldCommand.roll_toward(0.0, f, 1.0), 10)
        if f in pending:
            pending.discard(f)  # once: measured afresh when the gate says so
            raise StepInterrupted
        return 2 * f

    return measure


def test_each_step_is_measured_in_order_with_the_coils_at_zero_between() -> None:
    rig, gate = Rig(), Gate()
    out = run_steps(rig, [1.0, 2.0, 3.0], lambda f: f"{f:g} Hz", measure_with(rig), str, gate)
    assert out == [2.0, 4.0, 6.0]
    assert gate.done == [(0, "1 Hz", "2.0"), (1, "2 Hz", "4.0"), (2, "3 Hz", "6.0")]
    assert rig.log == ["hold", "zero"] * 3 + ["zero"]


def test_a_skipped_step_is_left_out_and_an_interrupted_one_measured_again() -> None:
    rig, gate = Rig(), Gate(skip=frozenset({0}))
    out = run_steps(rig, [1.0, 2.0], str, measure_with(rig, interrupt=frozenset({2.0})), str, gate)
    assert out == [4.0] and gate.asked == [0, 1, 1]  # asked again after the interruption
    assert [d[0] for d in gate.done] == [1]
    assert rig.log == ["hold", "zero", "hold", "zero", "zero"]


def test_the_gate_ends_the_sweep_with_the_coils_at_zero() -> None:
    rig, gate = Rig(), Gate(end_at=1)
    with pytest.raises(RuntimeError, match="aborted"):
        run_steps(rig, [1.0, 2.0, 3.0], str, measure_with(rig), str, gate)
    assert gate.asked == [0, 1] and rig.log == ["hold", "zero", "zero"]
