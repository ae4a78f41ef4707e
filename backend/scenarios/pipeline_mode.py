"""Pipeline mode of ``parkour sim``: render the world, run the product :class:`VisionPipeline`.

The robot is selected by a click on its true start position (as the operator would), the
targets are the scene's; the rolling frequency follows the scene's per-target speed.  While the
robot is not tracked (the click found no robot, or the tracker lost it) the operator clicks
again on its true position, ``RECLICK_FRAMES`` frames after the loss and as often again while
it lasts (:attr:`PipelineDriver.clicks`).
Stage times come from the pipeline's telemetry (perception stages, navigate, total) plus
``render`` (the simulated microscope, not part of the product loop).

The run's camera perturbations (:class:`hardware.sim.perturb.Perturbations`, seeded by the
run's seed) act in the renderer and in a :class:`hardware.sim.transport.FrameLink`: the
pipeline processes the frame the link delivers, and while none arrives (a dropped frame, or
the first ``latency`` frames) the coils keep the last command, as the rig's firmware does.
Each processed frame is scored against the snapshot it was rendered from
(:mod:`backend.scenarios.detection`), and :attr:`PipelineDriver.probe` measures the
perception's error against the truth and traces every collision to its decision
(:mod:`backend.scenarios.perception_error`).
"""

from __future__ import annotations

import time
from dataclasses import replace

from backend.loop.contract import LoopParams
from backend.loop.pipeline import FrameView, VisionPipeline
from backend.scenarios.detection import score_frame
from backend.scenarios.perception_error import PerceptionProbe
from backend.scenarios.registry import ScenarioSpec
from backend.scenarios.types import DriverStep, RunConfig
from backend.vision.config import PerceptionConfig, RobotConfig, SegmentConfig, TrackConfig
from backend.vision.types import RobotState
from hardware.protocols import FieldCommand, Frame
from hardware.sim.render import RenderConfig, Renderer
from hardware.sim.scenes import Scene
from hardware.sim.transport import FrameLink
from hardware.sim.world import WorldSnapshot
from planners.navigation.types import Mode

#: The robot filter's α before the ``robot`` fix (:class:`backend.scenarios.types.PerceptionFixes`).
ALPHA_BEFORE = 0.85
#: Frames an operator takes to click again on a robot that is not tracked (1 s at 25 fps).
RECLICK_FRAMES = 25


class PipelineDriver:
    """Rendered frames → :class:`VisionPipeline` → command."""

    def __init__(self, scene: Scene, spec: ScenarioSpec, cfg: RunConfig, seed: int = 0) -> None:
        self.scene = scene
        snap = scene.world.snapshot()
        perturb = scene.camera(cfg.camera.with_seed(seed))
        self.renderer = Renderer.for_world(scene.world, RenderConfig(perturb=perturb))
        self.link: FrameLink[tuple[Frame, WorldSnapshot]] = FrameLink(perturb)
        self._held = DriverStep(FieldCommand.off(), str(Mode.IDLE), 0, False, {})
        self.params = LoopParams(
            alpha=spec.alpha,
            robot_radius=snap.robot_radius,
            arrival_radius=spec.arrival_radius,
            frequency=scene.frequencies_hz[0],
            amplitude=scene.amplitude_mt,
            controller=cfg.controller,
            use_global=cfg.use_global,
        )
        track = TrackConfig() if cfg.fixes.manoeuvre else TrackConfig(manoeuvre_px=None)
        robot = RobotConfig(radius=snap.robot_radius)
        if not cfg.fixes.robot:
            robot = robot.model_copy(update={"alpha": ALPHA_BEFORE})
        perception = PerceptionConfig(robot=robot, track=track)
        segment: dict[str, object] = {"flat_field_px": cfg.flat_field_px}
        if cfg.threshold is not None:
            segment["method"] = cfg.threshold
        if scene.min_area is not None:  # the rig of the scene sets its own [segmentation]
            segment["min_area"] = scene.min_area
        checked = SegmentConfig.model_validate({**perception.segment.model_dump(), **segment})
        perception = perception.model_copy(update={"segment": checked})
        self.pipeline = VisionPipeline(
            self.params,
            perception,
            robot_speed_px=scene.speeds_px[0],
            nav=cfg.nav,
            safety_filter=cfg.safety_filter,
            view=FrameView.ANNOTATED,  # its videos keep the burned-in plan and HUD
            zone_buffer=cfg.fixes.buffer,
        )
        self.index = 0
        self._started = False
        self.clicks: list[int] = []  # world frames of every robot click
        self._untracked: int | None = None  # world frame since which the robot is not tracked
        self.probe = PerceptionProbe(seed, self.renderer.config.scale)

    def act(self, snap: WorldSnapshot) -> DriverStep:
        self.probe.world(snap)
        t0 = time.perf_counter()
        frame = Frame(self.renderer.render(snap), snap.t, snap.frame)
        render_ms = (time.perf_counter() - t0) * 1e3
        arrived = self.link.push(snap.frame, (frame, snap))
        if arrived is None:  # nothing arrives: the coils keep the last command
            held = {"render": render_ms}
            return replace(self._held, finished=False, stage_ms=held, image=None, detection=None)
        frame, seen = arrived
        targets = [(float(x), float(y)) for x, y in seen.targets]
        if not self._started:
            self.pipeline.process(frame, active=False)  # first frame: learn the frame size
            self.pipeline.set_targets(targets)
            self._started = True
        else:
            self.pipeline.move_targets(targets)
        if self._click_due(int(snap.frame)):
            self.pipeline.select_robot(float(seen.robot_pos[0]), float(seen.robot_pos[1]))
            self.clicks.append(int(snap.frame))
        out = self.pipeline.process(frame, active=True)
        if out.telemetry.robot_state is RobotState.TRACKING:
            self._untracked = None
        elif self._untracked is None:
            self._untracked = int(snap.frame)
        self._probe(out.command, str(out.telemetry.mode), out.telemetry.vetoed, seen, snap)
        self._follow_target(out.telemetry.target_index)
        stages = dict(out.telemetry.stage_ms)
        stages["nav"] = stages.get("plan", 0.0) + stages.get("escape", 0.0)
        stages["render"] = render_ms
        mode = str(out.telemetry.mode)
        self._held = DriverStep(
            out.command,
            mode,
            self.pipeline.navigator.target_index,
            out.finished,
            stages,
            out.annotated,  # drawn only if the runner's sink asks for it
            score_frame(out.telemetry, seen, snap, self.renderer.config.scale),
        )
        return self._held

    def _click_due(self, frame: int) -> bool:
        """The first frame, or RECLICK_FRAMES since the robot stopped being tracked and since
        the last click."""
        if not self.clicks:
            return True
        if self._untracked is None:
            return False
        return frame - max(self._untracked, self.clicks[-1]) >= RECLICK_FRAMES

    def _probe(
        self,
        command: FieldCommand,
        mode: str,
        vetoed: bool,
        seen: WorldSnapshot,
        now: WorldSnapshot,
    ) -> None:
        """Hand the frame the loop just acted on to :attr:`probe`."""
        perc = self.pipeline.perception
        if perc is None:
            return
        heading = None if command.is_off else command.heading
        self.probe.frame(perc, self.pipeline.observe(perc), heading, mode, vetoed, seen, now)

    def _follow_target(self, index: int | None) -> None:
        """Switch the rolling frequency/speed when the navigator moves to the next target."""
        if index is None or index == self.index:
            return
        k = min(index, len(self.scene.speeds_px) - 1)
        self.index = index
        self.pipeline.robot_speed_px = self.scene.speeds_px[k]
        self.params = replace(self.params, frequency=self.scene.frequencies_hz[k])
        self.pipeline.set_params(self.params)
