"""Test pipeline for the browser tests: the backend's oracle test double plus an
``obstacles`` list in the telemetry (``[{id, center: [x, y] px, radius px, static}]``, the
shape of :meth:`backend.vision.types.Perception.to_json`), so inflation can be clicked."""

from __future__ import annotations

from backend.loop_contract import StepOutput
from backend.rig import PipelineContext
from hardware.protocols import Frame
from tests.backend.fakes import StraightLinePipeline


class ObstacleTelemetryPipeline(StraightLinePipeline):
    def process(self, frame: Frame, active: bool) -> StepOutput:
        out = super().process(frame, active)
        snap = self.world.snapshot()
        out.telemetry["obstacles"] = [
            {
                "id": i,
                "center": [round(float(x), 2), round(float(y), 2)],
                "radius": float(r),
                "static": bool(s),
            }
            for i, ((x, y), r, s) in enumerate(
                zip(snap.obstacle_pos, snap.obstacle_radius, snap.obstacle_static, strict=True)
            )
        ]
        return out


def build_pipeline(ctx: PipelineContext) -> ObstacleTelemetryPipeline:
    """``PARKOUR_PIPELINE=tests.frontend.pipeline:build_pipeline``."""
    assert ctx.world is not None, "the test pipeline needs the simulated world"
    return ObstacleTelemetryPipeline(ctx.world)
