"""The :class:`~backend.telemetry.FrameTelemetry` of one pipeline frame."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from backend.telemetry import CoilTelemetry, FrameTelemetry, ObstacleTelemetry, RobotTelemetry
from backend.vision.types import Perception
from hardware.protocols import FieldCommand
from planners.navigation.types import Mode, NavDecision


def _xy(p: NDArray[np.float64] | None) -> tuple[float, float] | None:
    if p is None:
        return None
    return (round(float(p[0]), 2), round(float(p[1]), 2))


def telemetry(
    perc: Perception,
    decision: NavDecision | None,
    command: FieldCommand,
    stage_ms: dict[str, float],
    fps: float,
) -> FrameTelemetry:
    """The frame's report; ``fps`` is the camera frame rate [Hz] that turns the robot's speed
    [px/frame] into [µm/s] (None while the scale is unknown).  Obstacles carry their physical
    radius ½·d [px]."""
    r = perc.robot
    x, y = r.position if r.position is not None else (None, None)
    vx, vy = r.velocity
    speed_px = float(r.window_speed)
    um = perc.um_per_px
    d = decision
    return FrameTelemetry(
        robot_state=r.state,
        robot=RobotTelemetry(x=x, y=y, vx=vx, vy=vy),
        speed_px_frame=round(speed_px, 3),
        speed_um_s=None if um is None else round(speed_px * um * fps, 2),
        mode=Mode.IDLE if d is None else d.mode,
        case=None if d is None else d.case,
        target=None if d is None else _xy(d.target),
        target_index=None if d is None else d.target_index,
        distance=None if d is None or math.isnan(d.distance) else round(d.distance, 2),
        steer_point=None if d is None else _xy(d.steer_point),
        plan_status=None if d is None or d.plan is None else d.plan.status,
        vetoed=False if d is None else d.vetoed,
        command="off" if command.is_off else CoilTelemetry(
            alpha=round(command.alpha, 5), beta=round(command.beta, 5),
            frequency=command.frequency, amplitude=command.amplitude),
        n_obstacles=len(perc.obstacles),
        obstacles=tuple(
            ObstacleTelemetry(
                id=o.id,
                center=(round(o.center[0], 2), round(o.center[1], 2)),
                radius=round(0.5 * o.diameter, 2),
            )
            for o in perc.obstacles
        ),
        stage_ms={k: round(v, 4) for k, v in stage_ms.items()},
    )  # fmt: skip
