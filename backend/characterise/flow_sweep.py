"""Net velocity against the flow rate on a rig (paper Fig. 8G), through the product's own
camera → perception → tracking path and a pump, so the same sweep runs on the simulated and
the real rig, from the command line and as a characterisation protocol.

Each step is one flow rate at one field frequency (Fig. 8G: 20, 40 and 60 Hz): the pump sets
the flow, and the coils roll the robot upstream and then downstream (the flow runs along
``axis`` in the image); in each leg ``settle_frames`` frames are discarded, then the tracked
positions of ``frames`` frames are fitted against the times they were taken (least squares):
the slope along the heading is the net velocity [µm/s].  Both legs together carry the robot
downstream by twice the flow's share, so when it has wandered more than ``recentre_px`` from
where it started, the pump stops and the coils roll it back (at the first frequency) before
the next step, whose flow is set again.  The coils go to zero between legs, and the coils and
the pump stop at the end, even when a step fails.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from backend.characterise.field_rig import FieldRig, RobotNotTracked, StepGate, run_steps, track
from hardware.protocols import FieldCommand

Point = tuple[float, float]


class FlowPump(Protocol):
    """Sets the channel's flow rate [µL/min] and stops it; both wait for the pump's answer and
    raise when it refuses (a :class:`hardware.protocols.Pump` is one)."""

    def set_flow(self, ul_per_min: float) -> None: ...

    def stop(self) -> None: ...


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

    def steps(self) -> list[tuple[float, float]]:
        """(rate [µL/min], frequency [Hz]) of each step, in order."""
        return [(q, f) for q in self.rates_ul_min for f in self.frequencies_hz]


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
    """What the sweep drives: the field, the pump, the image scale [µm/px], the channel's mean
    flow speed for a rate (ū [µm/s] of Q [µL/min]) and its profile φ at an image point [px]."""

    field: FieldRig
    pump: FlowPump
    um_per_px: float
    mean_speed: Callable[[float], float]
    profile: Callable[[Point], float]


def sweep_flow(
    rig: FlowRig,
    config: FlowSweepConfig,
    progress: Callable[[FlowSample], None] | None = None,
    gate: StepGate | None = None,
) -> list[FlowSample]:
    """Run the sweep with the robot already selected; see the module doc.  ``progress`` hears
    of each leg, ``gate`` (a protocol) may rest, pause, skip or end before each step."""
    try:
        home, _ = track(rig.field, "before the sweep")

        def measure(step: tuple[float, float]) -> list[FlowSample]:
            rate, frequency = step
            rig.pump.set_flow(rate)  # again after a recentring or a pause stopped it
            legs = []
            for upstream in (True, False):
                legs.append(_leg(rig, config, rate, frequency, upstream))
                rig.field.zero()
                if progress is not None:
                    progress(legs[-1])
            _recentre(rig, config, home)
            return legs

        steps = run_steps(rig.field, config.steps(), _label, measure, _describe, gate)
    finally:
        rig.pump.stop()  # a fault here is raised, never hidden
    return [leg for legs in steps for leg in legs]


def _label(step: tuple[float, float]) -> str:
    return f"{step[0]:g} µL/min, {step[1]:g} Hz"


def _describe(legs: list[FlowSample]) -> str:
    up, down = legs
    return f"upstream {up.velocity_um_s:.1f} µm/s, downstream {down.velocity_um_s:.1f} µm/s"


def _leg(
    rig: FlowRig, config: FlowSweepConfig, rate: float, frequency: float, upstream: bool
) -> FlowSample:
    heading = config.axis + (math.pi if upstream else 0.0)
    frames = config.settle_frames + config.frames
    rig.field.hold(FieldCommand.roll_toward(heading, frequency, config.amplitude_mT), frames)
    times: list[float] = []
    positions: list[Point] = []
    where = f"at {rate:g} µL/min, {frequency:g} Hz, {'upstream' if upstream else 'downstream'}"
    for k in range(frames):
        frame = rig.field.next_frame()
        if frame.robot is None:
            raise RobotNotTracked(f"robot lost {where}; coils at zero, pump stopped")
        if k >= config.settle_frames:
            times.append(frame.t)
            positions.append(frame.robot)
    xy = np.asarray(positions, dtype=np.float64)
    t = np.asarray(times, dtype=np.float64)
    if np.ptp(t) <= 0:
        raise RobotNotTracked("frames carry no increasing capture time")
    along = xy @ np.array([math.cos(heading), math.sin(heading)])
    slope = float(np.polyfit(t - t[0], along, 1)[0])  # [px/s]
    centre = (float(xy[:, 0].mean()), float(xy[:, 1].mean()))
    return FlowSample(rate, rig.mean_speed(rate), frequency, upstream, heading,
                      slope * rig.um_per_px, rig.profile(centre), len(times))  # fmt: skip


def _recentre(rig: FlowRig, config: FlowSweepConfig, home: Point) -> None:
    """With the pump stopped, roll the robot back along the axis toward ``home`` when it has
    wandered more than ``recentre_px`` (there is no field between the steps otherwise)."""
    axis = np.array([math.cos(config.axis), math.sin(config.axis)])
    offset = _offset(track(rig.field, "after a step")[0], home, axis)
    if abs(offset) <= config.recentre_px:
        return
    rig.pump.stop()
    frequency, held = config.frequencies_hz[0], None
    for k in range(config.recentre_frames):
        heading = config.axis + (math.pi if offset > 0 else 0.0)
        if heading != held:  # back toward home (again, after an overshoot)
            command = FieldCommand.roll_toward(heading, frequency, config.amplitude_mT)
            rig.field.hold(command, config.recentre_frames - k)
            held = heading
        offset = _offset(track(rig.field, "while recentring")[0], home, axis)
        if abs(offset) <= config.recentre_tolerance_px:
            break
    rig.field.zero()


def _offset(position: Point, home: Point, axis: np.ndarray) -> float:
    return float((np.asarray(position) - np.asarray(home)) @ axis)
