"""Test doubles for exercising the runner and the API — never shipped as the product pipeline.

:class:`StraightLinePipeline` implements :class:`backend.loop.contract.FramePipeline` on a
real :mod:`hardware.sim` world: it "perceives" the robot from the world's true state (oracle)
and commands a straight roll toward the current target.  No obstacle avoidance, no vision.
Fault knobs (``hide_robot``, ``raise_next``) let tests drive every safety path.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from backend.loop.contract import (
    LoopParams,
    PipelineContext,
    SelectionError,
    SpeedModel,
    StepEvent,
    StepOutput,
    UnknownObstacle,
)
from backend.messages import EventKind, RunState
from backend.rig import Rig
from backend.settings import Settings
from backend.telemetry import FrameTelemetry, TelemetryMessage
from backend.vision.types import RobotState
from hardware.magnetics.helmholtz import HelmholtzRig
from hardware.protocols import (
    CameraSettings,
    CameraTimeout,
    DeviceFault,
    FieldCommand,
    Frame,
    SettingName,
    SettingRange,
)
from hardware.rig_config import PAPER_OBJECTIVES
from hardware.sim.camera import CameraMode, SimCamera
from hardware.sim.coils import SimCoils
from hardware.sim.disks import Disks
from hardware.sim.render import Renderer
from hardware.sim.robot import PRESETS, RollingRobot, Scale
from hardware.sim.world import World
from planners.navigation.types import Mode
from planners.navigation.veto import veto

START = (60.0, 60.0)
GOAL = (300.0, 220.0)


def small_world(seed: int = 0, size: tuple[int, int] = (400, 300)) -> World:
    """A 400×300 px arena, robot R = 8 px at START, two static cells away from the path."""
    params = PRESETS["no-flow-35hz"]
    robot = RollingRobot(np.asarray(START), 8.0, Scale.for_robot(params.radius_um, 8.0), params)
    cells = Disks(
        pos=np.array([[320.0, 60.0], [80.0, 240.0]]), vel=np.zeros((2, 2)),
        radius=np.array([15.0, 20.0]), static=np.array([True, True]),
    )  # fmt: skip
    return World(size, robot, cells, seed=seed)


@dataclass
class StraightLinePipeline:
    """Oracle + straight-line controller on ``world`` (see module docstring)."""

    world: World
    params: LoopParams = LoopParams()

    def __post_init__(self) -> None:
        self.targets: list[tuple[float, float]] = []
        self.waypoints: list[tuple[float, float]] = []
        self.inflation: dict[int, float] = {}
        self.selected = False
        self.index = 0
        self.hide_robot = False
        self.raise_next: Exception | None = None
        self.processed = 0
        self.um_per_px: float | None = None
        self.speed_model: SpeedModel | None = None

    def process(self, frame: Frame, active: bool) -> StepOutput:
        self.processed += 1
        if self.raise_next is not None:
            exc, self.raise_next = self.raise_next, None
            raise exc
        snap = self.world.snapshot()
        annotated = frame.image.copy()
        report: dict[str, object] = {
            "mode": Mode.GLOBAL, "n_obstacles": len(snap.obstacle_pos), "stage_ms": {"oracle": 0.0}
        }  # fmt: skip
        if not self.selected or self.hide_robot:
            tel = FrameTelemetry.model_validate(report)
            return StepOutput(FieldCommand.off(), annotated, tel, robot_lost=self.hide_robot)
        x, y = (float(v) for v in snap.robot_pos)
        vx, vy = (float(v) for v in snap.robot_vel)
        report.update(robot_state=RobotState.TRACKING, robot={"x": x, "y": y, "vx": vx, "vy": vy})
        cv2.circle(annotated, (round(x), round(y)), 12, (0, 255, 0), 2)
        if not active or self.index >= len(self.targets):
            return StepOutput(FieldCommand.off(), annotated, FrameTelemetry.model_validate(report))
        return self._drive(x, y, annotated, report)

    def _drive(self, x: float, y: float, annotated: Any, report: dict[str, object]) -> StepOutput:
        events: list[StepEvent] = []
        tx, ty = self.targets[self.index]
        distance = math.hypot(tx - x, ty - y)
        report.update(target=(tx, ty), target_index=self.index, distance=distance)
        if distance <= self.params.arrival_radius:
            events.append(StepEvent(EventKind.TARGET_REACHED, f"target {self.index} reached"))
            self.index += 1
            if self.index == len(self.targets) and self.params.loop_targets:
                self.index = 0
            if self.index >= len(self.targets):
                report["mode"] = Mode.ARRIVED
                tel = FrameTelemetry.model_validate(report)
                return StepOutput(FieldCommand.off(), annotated, tel, events, finished=True)
            tx, ty = self.targets[self.index]
        heading = math.atan2(ty - y, tx - x)
        cmd = FieldCommand.roll_toward(heading, self.params.frequency, self.params.amplitude)
        report["command"] = {
            "alpha": cmd.alpha, "beta": cmd.beta,
            "frequency": cmd.frequency, "amplitude": cmd.amplitude,
        }  # fmt: skip
        return StepOutput(cmd, annotated, FrameTelemetry.model_validate(report), events)

    def select_robot(self, x: float, y: float) -> tuple[float, float]:
        rx, ry = (float(v) for v in self.world.snapshot().robot_pos)
        if math.hypot(rx - x, ry - y) > 3 * self.world.robot.radius_px:
            raise SelectionError(f"no robot near ({x:g}, {y:g})")
        self.selected = True
        return (rx, ry)

    def set_targets(self, targets: list[tuple[float, float]]) -> None:
        self.targets = list(targets)
        self.index = min(self.index, len(self.targets))

    def set_waypoints(self, waypoints: list[tuple[float, float]]) -> None:
        self.waypoints = list(waypoints)

    def set_inflation(self, obstacle_id: int, delta: float) -> None:
        if not 0 <= obstacle_id < len(self.world.obstacles.pos):
            raise UnknownObstacle(obstacle_id)
        self.inflation[obstacle_id] = delta

    def set_params(self, params: LoopParams) -> None:
        self.params = params

    def reset_run(self) -> None:
        self.index = 0

    def set_scale(self, um_per_px: float) -> None:
        self.um_per_px = um_per_px

    def set_speed_model(self, model: SpeedModel | None) -> None:
        self.speed_model = model

    def assist(self, heading: float, speed: float) -> tuple[float | None, bool]:
        """The real collision veto on the world's true state (robot radius R, the cells'
        physical radii) at the robot's measured speed: the oracle twin of
        :meth:`VisionPipeline.assist` (``speed`` unused: the twin has no speed model)."""
        snap = self.world.snapshot()
        if not self.selected or self.hide_robot:
            return None, True
        v = max(1.0, float(np.hypot(*snap.robot_vel)))  # measured [px/frame], as on a real rig
        body = np.asarray(snap.obstacle_radius, dtype=np.float64) + snap.robot_radius
        return veto(
            np.asarray(snap.robot_pos, dtype=np.float64), heading, v,
            np.asarray(snap.obstacle_pos, dtype=np.float64).reshape(-1, 2),
            np.asarray(snap.obstacle_vel, dtype=np.float64).reshape(-1, 2), body,
        )  # fmt: skip


def build_pipeline(ctx: PipelineContext) -> StraightLinePipeline:
    """``PARKOUR_PIPELINE=tests.backend.fakes:build_pipeline`` for subprocess tests."""
    assert isinstance(ctx.world, World), "the test pipeline needs the simulated world"
    return StraightLinePipeline(ctx.world)


class FaultyCamera:
    """Wraps a camera; ``fail_with`` makes the next reads raise (CameraTimeout/DeviceFault)."""

    def __init__(self, inner: SimCamera) -> None:
        self.inner = inner
        self.fail_with: Exception | None = None
        self.delay_s = 0.0  # added to frame age: makes frames look stale

    def read(self, timeout: float) -> Frame:
        if self.fail_with is not None:
            if isinstance(self.fail_with, CameraTimeout):
                import time

                time.sleep(min(timeout, 0.05))
            raise self.fail_with
        frame = self.inner.read(timeout)
        return Frame(frame.image, frame.t_capture - self.delay_s, frame.seq)

    def close(self) -> None:
        self.inner.close()

    def limits(self) -> Mapping[SettingName, SettingRange]:
        return self.inner.limits()

    def settings(self) -> CameraSettings:
        return self.inner.settings()

    def configure(self, change: CameraSettings) -> CameraSettings:
        return self.inner.configure(change)


def make_rig(settings: Settings, world: World | None = None, mode: CameraMode = "paced") -> Rig:
    """A sim rig on :func:`small_world` with the test pipeline and fault-injecting camera."""
    world = world or small_world()
    camera = FaultyCamera(SimCamera(world, Renderer.for_world(world), mode=mode))
    return Rig(
        name="sim-test",
        camera=camera,
        coils=SimCoils(world),
        frame_size=world.size,
        um_per_px=world.robot.scale.um_per_px,
        fps=1.0 / world.dt,
        pipeline_factory=build_pipeline,
        settings=settings,
        world=world,
        monotonic_clock=mode == "paced",
        info={"rig": "sim-test"},
        coil_model=HelmholtzRig(),
        objectives=PAPER_OBJECTIVES,
        robot_radius_um=world.robot.params.radius_um,
    )


class RecordingObserver:
    """A :class:`backend.loop.status.RunnerObserver` that keeps what it is told, in memory."""

    def __init__(self) -> None:
        self.events: list[Any] = []
        self.states: list[Any] = []
        self.frames = 0
        self.messages: deque[TelemetryMessage] = deque(maxlen=100)  # the newest frames'
        self.runs: list[int | None] = []
        self.fail_on_run: Exception | None = None

    def on_frame(self, image: Any, frame: Frame, message: TelemetryMessage) -> None:
        self.frames += 1
        self.messages.append(message)

    def on_event(self, event: Any) -> None:
        self.events.append(event)

    def on_state(self, status: Any) -> None:
        self.states.append(status)

    def on_run(self, run_id: int | None) -> None:
        self.runs.append(run_id)
        if self.fail_on_run is not None and run_id is not None:
            raise self.fail_on_run

    def kinds(self) -> list[str]:
        return [str(e.kind) for e in self.events]


def telemetry_row(
    seq: int, t_capture: float, run_id: int | None = 1, **fields: Any
) -> TelemetryMessage:
    """A running frame's message as the runner files it; ``fields`` set the pipeline's report."""
    return TelemetryMessage(
        seq=seq, t_capture=t_capture, run_id=run_id, state=RunState.RUNNING,
        stale=False, lost_frames=0, fps=25.0, **fields,
    )  # fmt: skip


__all__ = [
    "DeviceFault",
    "FaultyCamera",
    "RecordingObserver",
    "StraightLinePipeline",
    "build_pipeline",
    "make_rig",
]
