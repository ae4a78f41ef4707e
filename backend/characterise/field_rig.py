"""What a characterisation sweep drives, and the loop over its steps, shared by ``parkour
characterise``, the dashboard's speed-model wizard and the characterisation protocols
(paper Fig. 8D and 8G), so the three run one implementation.

A sweep holds one field at a time (:meth:`FieldRig.hold`), reads the tracked robot frame by
frame (:meth:`FieldRig.next_frame`) and zeroes the field between steps and at the end
(:meth:`FieldRig.zero`).  :class:`DirectRig` is the command line's: it reads the camera and
perceives each frame itself.  :class:`backend.characterise.runner_rig.RunnerFieldRig` is the
served rig's: each hold is a field test of the runner, measured on the runner's own frames.

:func:`run_steps` runs the steps in order, asking a :class:`StepGate` (a protocol's pause,
skip, abort and rest) before each; a step that :class:`StepInterrupted` stops is zeroed and
the gate asked again (it is measured afresh unless the gate skips it).  The coils are at zero
between steps and at the end, whatever happened.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol, TypeVar

from backend.vision.perceive import Perceiver
from backend.vision.types import RobotState
from hardware.protocols import Camera, CoilDriver, FieldCommand

Point = tuple[float, float]
S = TypeVar("S")
R = TypeVar("R")
#: Frame-read timeout [s] during a sweep.
READ_TIMEOUT_S = 2.0


class RobotNotTracked(RuntimeError):
    """The robot was lost during a step (the sweep stops with the coils at zero)."""


class StepInterrupted(Exception):
    """The operator interrupted the step under way (pause, skip, abort): it is not measured."""


@dataclass(frozen=True, slots=True)
class TrackedFrame:
    """One frame as a sweep sees it: when it was taken [s] (the rig's frame clock), the robot's
    tracked centre [px] (None: not tracked) and the frame's width [px]."""

    t: float
    robot: Point | None
    width: int


class FieldRig(Protocol):
    """Holds a field, zeroes it, and hands over the next frame's tracked robot."""

    def hold(self, command: FieldCommand, frames: int) -> None:
        """Apply ``command`` for about ``frames`` frames (a rig may end it soon after)."""
        ...

    def zero(self) -> None: ...

    def next_frame(self) -> TrackedFrame:
        """The next frame from now (raises :class:`StepInterrupted`, or why it cannot go on)."""
        ...


class StepGate(Protocol):
    """Before each step: wait (rest, pause) and say whether it runs (False: skip it); raise to
    end the sweep.  After it: what it measured, in words."""

    def before(self, step: int, label: str) -> bool: ...

    def after(self, step: int, label: str, measured: str) -> None: ...


class DirectRig:
    """The :class:`FieldRig` of a rig the caller owns (``parkour characterise``): the coils are
    driven and the camera read and perceived here (the robot already selected in ``perceiver``)."""

    def __init__(self, camera: Camera, coils: CoilDriver, perceiver: Perceiver) -> None:
        self.camera, self.coils, self.perceiver = camera, coils, perceiver

    def hold(self, command: FieldCommand, frames: int) -> None:
        self.coils.apply(command)

    def zero(self) -> None:
        self.coils.zero()

    def next_frame(self) -> TrackedFrame:
        frame = self.camera.read(READ_TIMEOUT_S)
        robot = self.perceiver.process(frame).robot
        tracked = robot.state is RobotState.TRACKING and robot.position is not None
        return TrackedFrame(frame.t_capture, robot.position if tracked else None,
                            int(frame.image.shape[1]))  # fmt: skip


def track(rig: FieldRig, when: str) -> tuple[Point, TrackedFrame]:
    """The robot's position on the next frame (:class:`RobotNotTracked` ``when`` it is lost)."""
    frame = rig.next_frame()
    if frame.robot is None:
        raise RobotNotTracked(f"robot lost {when}; coils at zero")
    return frame.robot, frame


def run_steps(
    rig: FieldRig,
    steps: Sequence[S],
    label: Callable[[S], str],
    measure: Callable[[S], R],
    describe: Callable[[R], str],
    gate: StepGate | None = None,
) -> list[R]:
    """Measure each step in order (skipped ones left out); see the module docstring."""
    out: list[R] = []
    try:
        for k, step in enumerate(steps):
            while gate is None or gate.before(k, label(step)):
                try:
                    result = measure(step)
                except StepInterrupted:
                    rig.zero()
                    continue  # the gate says what next: measure it again, skip it, or end
                rig.zero()
                out.append(result)
                if gate is not None:
                    gate.after(k, label(step), describe(result))
                break
    finally:
        rig.zero()
    return out
