"""Net velocity against the flow rate on a rig (paper Fig. 8G), through the product's own
camera → perception → tracking path and its :class:`~hardware.protocols.Pump`, so the same
sweep runs on the simulated and the real rig.

For each flow rate the pump sets the flow, and at each field frequency (Fig. 8G: 20, 40 and
60 Hz) the coils roll the robot upstream and then downstream (the flow runs along ``axis`` in
the image); in each leg ``settle_frames`` frames are discarded, then the tracked positions of
``frames`` frames are fitted against their capture times (least squares): the slope along the
heading is the net velocity [µm/s].  Both legs together carry the robot downstream by twice
the flow's share, so when it has wandered more than ``recentre_px`` from where it started, the
pump stops and the coils roll it back (at the first frequency) before the next frequency or
rate, whose flow is set again.  The coils go to zero between legs, and the coils and the pump
stop at the end, even when a step fails.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from backend.characterise.speed_sweep import READ_TIMEOUT_S, RobotNotTracked
from backend.vision.perceive import Perceiver
from backend.vision.types import RobotState
from hardware.protocols import Camera, CoilDriver, FieldCommand, Pump

Point = tuple[float, float]


@dataclass(frozen=True, slots=True)
class FlowSweepConfig:
    """Flow rates [µL/min], field frequencies [Hz] and amplitude B0 [mT], frames measured and
    discarded per leg, the downstream direction in the image [rad], and the recentring: how
    far the robot may wander [px], how close it comes back [px], in at most how many frames."""

    rates_ul_min: tuple[float, ...]
    frequencies_hz: tuple[float, ...] = (40.0,)
    amplitude_mT: float = 5.0
    frames: int = 30
    settle_frames: int = 5
    axis: float = 0.0
    recentre_px: float = 150.0
    recentre_tolerance_px: float = 10.0
    recentre_frames: int = 300


@dataclass(frozen=True, slots=True)
class FlowSample:
    """One leg: the rate [µL/min], the mean flow speed ū = Q/A [µm/s], the field frequency
    [Hz], whether it was steered upstream, its heading [rad], the net velocity along that
    heading [µm/s] (> 0: it moved where it was steered), the flow profile φ at its mean
    position, and the frames tracked."""

    rate_ul_min: float
    mean_speed_um_s: float
    frequency_hz: float
    upstream: bool
    heading: float
    velocity_um_s: float
    profile: float
    frames: int


@dataclass(frozen=True, slots=True)
class FlowRig:
    """What the sweep drives: the devices, the image scale [µm/px], the channel's mean flow
    speed for a rate (ū [µm/s] of Q [µL/min]) and its profile φ at an image point [px]."""

    camera: Camera
    coils: CoilDriver
    pump: Pump
    um_per_px: float
    mean_speed: Callable[[float], float]
    profile: Callable[[Point], float]


def sweep_flow(
    rig: FlowRig,
    perceiver: Perceiver,
    config: FlowSweepConfig,
    progress: Callable[[FlowSample], None] | None = None,
) -> list[FlowSample]:
    """Run the sweep with the robot already selected in ``perceiver``; see the module doc."""
    samples: list[FlowSample] = []
    try:
        home = _track(rig.camera, perceiver, "before the sweep")
        for rate in config.rates_ul_min:
            for frequency in config.frequencies_hz:
                rig.pump.set_flow(rate)  # again after a recentring stopped it
                for upstream in (True, False):
                    heading = config.axis + (math.pi if upstream else 0.0)
                    command = FieldCommand.roll_toward(heading, frequency, config.amplitude_mT)
                    rig.coils.apply(command)
                    sample = _measure(rig, perceiver, config, rate, frequency, upstream, heading)
                    rig.coils.zero()
                    samples.append(sample)
                    if progress is not None:
                        progress(sample)
                _recentre(rig, perceiver, config, home)
    finally:
        try:
            rig.coils.zero()
        finally:
            rig.pump.stop()  # a PumpFault here is raised, never hidden
    return samples


def _measure(
    rig: FlowRig,
    perceiver: Perceiver,
    config: FlowSweepConfig,
    rate: float,
    frequency: float,
    upstream: bool,
    heading: float,
) -> FlowSample:
    times: list[float] = []
    positions: list[Point] = []
    where = f"at {rate:g} µL/min, {frequency:g} Hz, {'upstream' if upstream else 'downstream'}"
    for k in range(config.settle_frames + config.frames):
        perc = perceiver.process(rig.camera.read(READ_TIMEOUT_S))
        robot = perc.robot
        if robot.state is not RobotState.TRACKING or robot.position is None:
            raise RobotNotTracked(f"robot lost {where}; coils at zero, pump stopped")
        if k >= config.settle_frames:
            times.append(perc.t_capture)
            positions.append(robot.position)
    xy = np.asarray(positions, dtype=np.float64)
    t = np.asarray(times, dtype=np.float64)
    if np.ptp(t) <= 0:
        raise RobotNotTracked("frames carry no increasing capture time")
    along = xy @ np.array([math.cos(heading), math.sin(heading)])
    slope = float(np.polyfit(t - t[0], along, 1)[0])  # [px/s]
    centre = (float(xy[:, 0].mean()), float(xy[:, 1].mean()))
    return FlowSample(rate, rig.mean_speed(rate), frequency, upstream, heading,
                      slope * rig.um_per_px, rig.profile(centre), len(times))  # fmt: skip


def _recentre(rig: FlowRig, perceiver: Perceiver, config: FlowSweepConfig, home: Point) -> None:
    """With the pump stopped, roll the robot back along the axis toward ``home`` when it has
    wandered more than ``recentre_px`` (there is no field between the steps otherwise)."""
    axis = np.array([math.cos(config.axis), math.sin(config.axis)])
    offset = _offset(_track(rig.camera, perceiver, "after a step"), home, axis)
    if abs(offset) <= config.recentre_px:
        return
    rig.pump.stop()
    for _ in range(config.recentre_frames):
        heading = config.axis + (math.pi if offset > 0 else 0.0)
        frequency = config.frequencies_hz[0]
        rig.coils.apply(FieldCommand.roll_toward(heading, frequency, config.amplitude_mT))
        offset = _offset(_track(rig.camera, perceiver, "while recentring"), home, axis)
        if abs(offset) <= config.recentre_tolerance_px:
            break
    rig.coils.zero()


def _offset(position: Point, home: Point, axis: np.ndarray) -> float:
    return float((np.asarray(position) - np.asarray(home)) @ axis)


def _track(camera: Camera, perceiver: Perceiver, when: str) -> Point:
    robot = perceiver.process(camera.read(READ_TIMEOUT_S)).robot
    if robot.state is not RobotState.TRACKING or robot.position is None:
        raise RobotNotTracked(f"robot lost {when}; coils at zero, pump stopped")
    return robot.position
