"""Per-frame telemetry message of the runner (``op: telemetry``) and its small helpers."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

from backend.loop.contract import LoopParams, StepOutput
from backend.messages import RunState
from backend.telemetry import CoilCurrents, TelemetryMessage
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
    state: RunState,
    stale: bool,
    lost_frames: int,
    fps: float,
    seconds: dict[str, float],
    currents: tuple[float, float, float] | None = None,
) -> TelemetryMessage:
    """The pipeline's report plus the runner's fields; ``t_capture`` is Unix epoch [s],
    ``stage_ms`` merges the pipeline's stages with the runner's (``pipeline``, ``coils``) and
    ``currents`` are the coil pairs' peak currents (x, y, z) [A]."""
    report = out.telemetry
    stage_ms = {**report.stage_ms, **{k: round(v * 1e3, 3) for k, v in seconds.items()}}
    return TelemetryMessage(
        **{**dict(report), "stage_ms": stage_ms},  # the report's fields, already validated
        seq=frame.seq,
        t_capture=time.time() - age_s,
        run_id=run_id,
        state=state,
        stale=stale,
        lost_frames=lost_frames,
        fps=round(fps, 2),
        currents=None if currents is None else CoilCurrents(
            x=round(currents[0], 5), y=round(currents[1], 5), z=round(currents[2], 5)
        ),
    )  # fmt: skip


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
