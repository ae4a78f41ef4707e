"""Per-frame telemetry message of the runner (``op: telemetry``) and its small helpers."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

from backend.loop.contract import LoopParams, StepOutput
from hardware.protocols import Frame


@dataclass
class FpsMeter:
    """Exponentially averaged loop rate [Hz] (weight 0.1 per frame)."""

    fps: float = 0.0
    _last: float | None = None

    def tick(self, now: float) -> float:
        if self._last is not None and now > self._last:
            rate = 1.0 / (now - self._last)
            self.fps = rate if self.fps == 0 else 0.9 * self.fps + 0.1 * rate
        self._last = now
        return self.fps


def telemetry_message(
    frame: Frame,
    out: StepOutput,
    *,
    age_s: float,
    run_id: int | None,
    state: str,
    stale: bool,
    lost_frames: int,
    fps: float,
    seconds: dict[str, float],
) -> dict[str, Any]:
    """The pipeline's telemetry plus the runner's fields; ``t_capture`` is Unix epoch [s] and
    ``stage_ms`` merges the pipeline's stages with the runner's (``pipeline``, ``coils``)."""
    stage_ms = dict(as_dict(out.telemetry.get("stage_ms")))
    stage_ms.update({k: round(v * 1e3, 3) for k, v in seconds.items()})
    return {
        **out.telemetry,
        "op": "telemetry",
        "seq": frame.seq,
        "t_capture": time.time() - age_s,
        "run_id": run_id,
        "state": state,
        "stale": stale,
        "lost_frames": lost_frames,
        "fps": round(fps, 2),
        "stage_ms": stage_ms,
    }


def as_dict(value: object) -> dict[str, Any]:
    return dict(value) if isinstance(value, dict) else {}


def robot_of(out: StepOutput) -> tuple[float, float] | None:
    """The tracked robot position from the pipeline's telemetry, when it reports one."""
    robot = as_dict(out.telemetry.get("robot"))
    if robot.get("x") is None or robot.get("y") is None:
        return None
    return (float(robot["x"]), float(robot["y"]))


def params_dict(params: LoopParams) -> dict[str, Any]:
    return {
        "alpha": params.alpha,
        "robot_radius": params.robot_radius,
        "arrival_radius": params.arrival_radius,
        "frequency": params.frequency,
        "amplitude": params.amplitude,
        "controller": str(params.controller),
        "use_global": params.use_global,
        "loop_targets": params.loop_targets,
    }
