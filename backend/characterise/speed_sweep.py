"""Speed against rotation frequency on a rig (paper Fig. 8D), through the product's own
camera → perception → tracking path, so the same sweep runs on the simulated and the real rig,
from the command line (:class:`~backend.characterise.field_rig.DirectRig`), the dashboard's
speed-model wizard and a characterisation protocol (the runner's field tests).

For each frequency the coils roll the robot along ±x, toward the middle of the frame from
where it is (so it stays in view, clear of the side walls); ``settle_frames`` frames are
discarded, then the tracked positions of ``frames`` frames are fitted against the times they
were taken (least squares), and the slope along the heading is the speed [µm/s].  The coils
go to zero between frequencies, and always at the end, even when a step fails.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from backend.characterise.field_rig import (
    FieldRig,
    RobotNotTracked,
    StepGate,
    TrackedFrame,
    run_steps,
    track,
)
from hardware.protocols import FieldCommand


@dataclass(frozen=True, slots=True)
class SweepConfig:
    """Frequencies [Hz], field amplitude B0 [mT], frames measured and discarded per step."""

    frequencies_hz: tuple[float, ...]
    amplitude_mT: float = 5.0
    frames: int = 40
    settle_frames: int = 5


@dataclass(frozen=True, slots=True)
class SpeedSample:
    """One step: frequency [Hz], heading [rad], measured speed [µm/s], frames tracked."""

    frequency_hz: float
    heading: float
    speed_um_s: float
    frames: int


def sweep_speed(
    rig: FieldRig,
    um_per_px: float,
    config: SweepConfig,
    progress: Callable[[SpeedSample], None] | None = None,
    gate: StepGate | None = None,
) -> list[SpeedSample]:
    """Run the sweep with the robot already selected; see the module doc.  ``progress`` hears
    of each sample, ``gate`` (a protocol) may rest, pause, skip or end before each step."""
    _, last = track(rig, "before the sweep")
    seen = [last]

    def measure(frequency: float) -> SpeedSample:
        sample, seen[0] = _measure(rig, um_per_px, config, frequency, seen[0])
        if progress is not None:
            progress(sample)
        return sample

    return run_steps(rig, config.frequencies_hz, lambda f: f"{f:g} Hz", measure,
                     lambda s: f"{s.speed_um_s:.1f} µm/s", gate)  # fmt: skip


def toward_middle(frame: TrackedFrame) -> float:
    """+x [rad 0] when the robot is left of the frame's middle (or not seen), else −x [π]."""
    return 0.0 if frame.robot is None or frame.robot[0] < frame.width / 2 else math.pi


def _measure(
    rig: FieldRig, um_per_px: float, config: SweepConfig, frequency: float, last: TrackedFrame
) -> tuple[SpeedSample, TrackedFrame]:
    heading = toward_middle(last)
    rig.hold(FieldCommand.roll_toward(heading, frequency, config.amplitude_mT),
             config.settle_frames + config.frames)  # fmt: skip
    times: list[float] = []
    positions: list[tuple[float, float]] = []
    for k in range(config.settle_frames + config.frames):
        last = rig.next_frame()
        if last.robot is None:
            raise RobotNotTracked(f"robot lost at {frequency:g} Hz; coils at zero")
        if k >= config.settle_frames:
            times.append(last.t)
            positions.append(last.robot)
    speed = speed_along(times, positions, heading) * um_per_px
    return SpeedSample(frequency, heading, speed, len(times)), last


def speed_along(
    times: Sequence[float], positions: Sequence[tuple[float, float]], heading: float
) -> float:
    """Least-squares slope [px/s] of the position along ``heading`` against time."""
    t = np.asarray(times, dtype=np.float64)
    xy = np.asarray(positions, dtype=np.float64)
    along = xy @ np.array([math.cos(heading), math.sin(heading)])
    if np.ptp(t) <= 0:
        raise RobotNotTracked("frames carry no increasing capture time")
    slope = np.polyfit(t - t[0], along, 1)[0]
    return float(slope)
