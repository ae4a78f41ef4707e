"""Pipeline mode of ``parkour sim``: render the world, run the product :class:`VisionPipeline`.

The robot is selected by a click on its true start position (as the operator would), the
targets are the scene's; the rolling frequency follows the scene's per-target speed.
Stage times come from the pipeline's telemetry (perception stages, navigate, total) plus
``render`` (the simulated microscope, not part of the product loop).
"""

from __future__ import annotations

import time
from dataclasses import replace

from backend.loop.contract import LoopParams
from backend.loop.pipeline import FrameView, VisionPipeline
from backend.scenarios.registry import ScenarioSpec
from backend.scenarios.types import DriverStep, RunConfig
from backend.vision.config import PerceptionConfig, RobotConfig
from hardware.protocols import Frame
from hardware.sim.render import Renderer
from hardware.sim.scenes import Scene
from hardware.sim.world import WorldSnapshot


class PipelineDriver:
    """Rendered frames → :class:`VisionPipeline` → command."""

    def __init__(self, scene: Scene, spec: ScenarioSpec, cfg: RunConfig) -> None:
        self.scene = scene
        snap = scene.world.snapshot()
        self.renderer = Renderer.for_world(scene.world)
        self.params = LoopParams(
            alpha=spec.alpha,
            robot_radius=snap.robot_radius,
            arrival_radius=spec.arrival_radius,
            frequency=scene.frequencies_hz[0],
            amplitude=scene.amplitude_mt,
            controller=cfg.controller,
            use_global=cfg.use_global,
        )
        perception = PerceptionConfig(robot=RobotConfig(radius=snap.robot_radius))
        self.pipeline = VisionPipeline(
            self.params,
            perception,
            robot_speed_px=scene.speeds_px[0],
            nav=cfg.nav,
            safety_filter=cfg.safety_filter,
            view=FrameView.ANNOTATED,  # its videos keep the burned-in plan and HUD
        )
        self.index = 0
        self._selected = False

    def act(self, snap: WorldSnapshot) -> DriverStep:
        t0 = time.perf_counter()
        frame = Frame(self.renderer.render(snap), snap.t, snap.frame)
        render_ms = (time.perf_counter() - t0) * 1e3
        if not self._selected:
            self.pipeline.process(frame, active=False)  # first frame: learn the frame size
            self.pipeline.select_robot(float(snap.robot_pos[0]), float(snap.robot_pos[1]))
            self.pipeline.set_targets([(float(x), float(y)) for x, y in snap.targets])
            self._selected = True
        else:
            self.pipeline.move_targets([(float(x), float(y)) for x, y in snap.targets])
        out = self.pipeline.process(frame, active=True)
        self._follow_target(out.telemetry.target_index)
        stages = dict(out.telemetry.stage_ms)
        stages["nav"] = stages.get("plan", 0.0) + stages.get("escape", 0.0)
        stages["render"] = render_ms
        mode = str(out.telemetry.mode)
        return DriverStep(
            out.command,
            mode,
            self.pipeline.navigator.target_index,
            out.finished,
            stages,
            out.annotated,  # drawn only if the runner's sink asks for it
        )

    def _follow_target(self, index: int | None) -> None:
        """Switch the rolling frequency/speed when the navigator moves to the next target."""
        if index is None or index == self.index:
            return
        k = min(index, len(self.scene.speeds_px) - 1)
        self.index = index
        self.pipeline.robot_speed_px = self.scene.speeds_px[k]
        self.params = replace(self.params, frequency=self.scene.frequencies_hz[k])
        self.pipeline.set_params(self.params)
