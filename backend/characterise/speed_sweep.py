"""Speed against rotation frequency on a rig (paper Fig. 8D), through the product's own
camera → perception → tracking path, so the same sweep runs on the simulated and the real rig.

For each frequency the coils roll the robot along a heading that alternates between +x and −x
(so it stays in view); ``settle_frames`` frames are discarded, then the tracked positions of
``frames`` frames are fitted against their capture times (least squares), and the slope along
the heading is the speed [µm/s].  The coils go to zero between frequencies, and always at the
end, even when a step fails.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from backend.vision.perceive import Perceiver
from backend.vision.types import RobotState
from hardware.protocols import Camera, CoilDriver, FieldCommand

#: Frame-read timeout [s] during a sweep.
READ_TIMEOUT_S = 2.0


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


class RobotNotTracked(RuntimeError):
    """The robot was lost during a step (the sweep stops with the coils at zero)."""


def sweep_speed(
    camera: Camera,
    coils: CoilDriver,
    perceiver: Perceiver,
    um_per_px: float,
    config: SweepConfig,
    progress: Callable[[SpeedSample], None] | None = None,
) -> list[SpeedSample]:
    """Run the sweep with the robot already selected in ``perceiver``; see the module doc."""
    samples: list[SpeedSample] = []
    try:
        for i, f in enumerate(config.frequencies_hz):
            heading = 0.0 if i % 2 == 0 else math.pi
            coils.apply(FieldCommand.roll_toward(heading, f, config.amplitude_mT))
            sample = _measure(camera, perceiver, um_per_px, config, f, heading)
            coils.zero()
            samples.append(sample)
            if progress is not None:
                progress(sample)
    finally:
        coils.zero()
    return samples


def _measure(
    camera: Camera,
    perceiver: Perceiver,
    um_per_px: float,
    config: SweepConfig,
    frequency: float,
    heading: float,
) -> SpeedSample:
    times: list[float] = []
    positions: list[tuple[float, float]] = []
    for k in range(config.settle_frames + config.frames):
        perc = perceiver.process(camera.read(READ_TIMEOUT_S))
        robot = perc.robot
        if robot.state is not RobotState.TRACKING or robot.position is None:
            raise RobotNotTracked(f"robot lost at {frequency:g} Hz; coils at zero")
        if k >= config.settle_frames:
            times.append(perc.t_capture)
            positions.append(robot.position)
    return SpeedSample(
        frequency, heading, speed_along(times, positions, heading) * um_per_px, len(times)
    )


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
