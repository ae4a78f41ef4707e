"""The JSON-able telemetry dict of one pipeline frame (``StepOutput.telemetry``)."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from backend.vision.types import Perception
from hardware.protocols import FieldCommand
from planners.navigation.types import NavDecision


def _xy(p: NDArray[np.float64] | None) -> list[float] | None:
    if p is None:
        return None
    return [round(float(p[0]), 2), round(float(p[1]), 2)]


def telemetry(
    perc: Perception,
    decision: NavDecision | None,
    command: FieldCommand,
    stage_ms: dict[str, float],
    fps: float,
) -> dict[str, object]:
    """Robot x/y/vx/vy [px, px/frame], speed [µm/s when the scale is known], navigator mode,
    escape case, target, distance [px], command (α [rad], f [Hz], B0 [mT] or off), obstacle
    count, obstacles (id, centre, physical radius ½·d [px]; streamed, not recorded) and
    per-stage times [ms]; ``fps`` is the camera frame rate [Hz] that turns px/frame into µm/s."""
    r = perc.robot
    x, y = r.position if r.position is not None else (None, None)
    vx, vy = r.velocity
    speed_px = float(r.window_speed)
    um = perc.um_per_px
    tel: dict[str, object] = {
        "seq": perc.seq,
        "robot_state": str(r.state),
        "robot": {"x": x, "y": y, "vx": vx, "vy": vy},
        "speed_px_frame": round(speed_px, 3),
        "speed_um_s": None if um is None else round(speed_px * um * fps, 2),
        "mode": "idle" if decision is None else str(decision.mode),
        "case": None if decision is None else decision.case,
        "target": None if decision is None else _xy(decision.target),
        "target_index": None if decision is None else decision.target_index,
        "distance": None if decision is None or math.isnan(decision.distance)
        else round(decision.distance, 2),
        "steer_point": None if decision is None else _xy(decision.steer_point),
        "plan_status": None if decision is None or decision.plan is None
        else str(decision.plan.status),
        "vetoed": False if decision is None else decision.vetoed,
        "command": "off" if command.is_off else {
            "alpha": round(command.alpha, 5), "beta": round(command.beta, 5),
            "frequency": command.frequency, "amplitude": command.amplitude},
        "n_obstacles": len(perc.obstacles),
        "obstacles": [
            {
                "id": o.id,
                "center": [round(o.center[0], 2), round(o.center[1], 2)],
                "radius": round(0.5 * o.diameter, 2),
            }
            for o in perc.obstacles
        ],
        "stage_ms": {k: round(v, 4) for k, v in stage_ms.items()},
    }  # fmt: skip
    return tel
