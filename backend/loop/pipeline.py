"""The product per-frame pipeline (docs/architecture.md): vision → navigator → field command →
picture, written once and used by the web runner and ``parkour sim --mode pipeline``.

:class:`VisionPipeline` implements :class:`backend.loop.contract.FramePipeline`, and
:class:`~backend.loop.contract.TunableSegmentation` for the operator's live segmentation.
Each frame:

1. :class:`backend.vision.perceive.Perceiver` segments and tracks (safety radii of paper
   Eq. 2, r_i = ½·d_i + R + δ_i; walls and large contours as g×g cells);
2. :func:`observation` turns the perception into a :class:`NavObservation` (cells inherit
   their obstacle's velocity; contact radii for the collision veto are the physical radius
   ½·d_i/√2 + R of a round blob, ½·g + R for a cell; a round blob's safety radius is at
   least its contact radius plus the paper's one-frame buffer δ = v_m + v̂_c,max);
3. :class:`planners.navigation.navigator.Navigator` decides a heading or HOLD;
4. the command is ``FieldCommand.roll_toward(θ, f, B0)`` (α = θ + π/2, β = π/2;
   Algorithm 2) or ``FieldCommand.off()`` when holding, arrived, inactive or the robot is lost;
5. the picture, downscaled to ``annotate_width`` [px] (the stream size) off the control
   thread, is chosen by ``view`` (:class:`FrameView`): ``RAW`` (the product stream) is the
   camera frame with nothing drawn on it, and the telemetry carries what the dashboard draws
   over it (plan path, escape zone, selection outcome; :mod:`backend.loop.frame_telemetry`);
   ``ANNOTATED`` (offline videos) burns plan, targets, case label and HUD in with
   :func:`backend.vision.annotate.annotate`.

The commanded speed v_m [px/frame] (arrow length, one-frame buffers) is ``robot_speed_px``
when the caller knows it, else ``speed_model(f)`` (the rolling model at the commanded
frequency f [Hz]), else the robot's measured 15-frame speed.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from enum import StrEnum
from functools import partial

import numpy as np
from numpy.typing import NDArray

from backend.loop.contract import (
    LoopParams,
    NavSettings,
    PipelineContext,
    SelectionError,
    SpeedModel,
    StepEvent,
    StepOutput,
    UnknownObstacle,
)
from backend.loop.controllers import make_escape, make_global_planner
from backend.loop.frame_telemetry import telemetry
from backend.messages import EventKind, Severity
from backend.telemetry import SelectionTelemetry
from backend.vision.annotate import Overlay, annotate, raw_frame
from backend.vision.config import PerceptionConfig
from backend.vision.perceive import Perceiver
from backend.vision.tuning import MaskTap, SegmentationSettings, settings_of, with_settings
from backend.vision.types import Perception, RobotState, VisionError
from hardware.protocols import FieldCommand, Frame
from planners.escape.types import EscapeCase
from planners.navigation.navigator import Navigator
from planners.navigation.types import Mode, NavDecision, NavObservation
from planners.navigation.veto import veto

_SQRT2 = math.sqrt(2.0)


class FrameView(StrEnum):
    """What the pipeline's picture shows (:attr:`StepOutput.annotated`)."""

    RAW = "raw"  # the camera frame only: the client draws overlay and HUD from the telemetry
    ANNOTATED = "annotated"  # plan, markers, case label and HUD burned in (offline videos)


def observation(perc: Perception, robot_speed: float, buffer: bool = True) -> NavObservation | None:
    """Navigator input from one perception result; None while the robot is not tracked.

    With ``buffer``, a round obstacle's safety radius is at least its contact radius plus the
    one-frame buffer δ = v_m + v̂_c,max of the paper's simulation (v̂_c,max the fastest
    tracked obstacle [px/frame]): r_i = max(½·d_i, ½·d_i/√2 + δ) + R + δ_i, the zone of
    oracle mode (:mod:`backend.scenarios.oracle`) and the one the DQN's one-frame collision
    filter assumes (it subtracts δ to get the contact radius).  Without it, a 25 px disk's zone
    (√2·25 + R) is 7.6 px smaller than that (issue #14 item 2)."""
    r = perc.robot
    if r.state is not RobotState.TRACKING or r.position is None:
        return None
    delta = robot_speed + _fastest(perc) if buffer else 0.0
    centres, radii, vel, body = [], [], [], []
    for ob in perc.obstacles:
        if ob.discretised:
            k = len(ob.cells)
            centres.append(ob.cells)
            radii.append(np.full(k, ob.cell_radius))
            half_diag = ob.cell_radius - r.radius - ob.inflation  # ½·√2·g
            body.append(np.full(k, ob.cell_radius - half_diag * (1.0 - 1.0 / _SQRT2)))
            vel.append(np.tile(ob.velocity, (k, 1)))
        else:
            contact = ob.radius - ob.diameter * (0.5 - 0.5 / _SQRT2)  # ½·d/√2 + R + δ_i
            centres.append(np.array([ob.center]))
            radii.append(np.array([max(ob.radius, contact + delta)]))
            body.append(np.array([contact]))
            vel.append(np.array([ob.velocity]))
    h, w = perc.shape
    return NavObservation.create(
        r.position,
        robot_speed,
        np.concatenate(centres) if centres else (),
        np.concatenate(radii) if radii else (),
        np.concatenate(vel) if vel else None,
        r.velocity,
        (w, h),
        np.concatenate(body) if body else None,
        r.radius,
    )


def _fastest(perc: Perception) -> float:
    """v̂_c,max: the fastest round obstacle's speed [px/frame] (0 without one)."""
    speeds = [math.hypot(*ob.velocity) for ob in perc.obstacles if not ob.discretised]
    return max(speeds, default=0.0)


def _nav_key(p: LoopParams) -> tuple[object, ...]:
    """The parameters that require a new navigator when they change."""
    return (p.alpha, p.arrival_radius, p.controller, p.use_global, p.loop_targets)


class VisionPipeline:
    """Perceiver + Navigator + the frame's picture; see the module docstring."""

    def __init__(
        self,
        params: LoopParams | None = None,
        perception: PerceptionConfig | None = None,
        *,
        robot_speed_px: float | None = None,
        nav: NavSettings | None = None,
        safety_filter: bool = True,
        speed_model: Callable[[float], float] | None = None,
        annotate_width: int | None = 1024,
        fps: float = 25.0,
        view: FrameView = FrameView.RAW,
        zone_buffer: bool = True,
    ) -> None:
        self.params = params or LoopParams()
        self.zone_buffer = zone_buffer  # the one-frame buffer δ in the zones (observation)
        self.fps = fps  # camera frame rate [Hz]: px/frame → µm/s
        self.perceiver = Perceiver(perception)
        self.perceiver.robot.radius = self.params.robot_radius
        self.robot_speed_px = robot_speed_px
        self.speed_model = speed_model
        self.fitted: SpeedModel | None = None  # the operator's calibration, over the rig's
        self.annotate_width = annotate_width
        self.view = view
        self.nav = nav or NavSettings()
        self.safety_filter = safety_filter
        self.targets: list[tuple[float, float]] = []
        self.waypoints: list[tuple[float, float]] = []
        self._shape: tuple[int, int] | None = None
        self._lost = False
        self._last: Perception | None = None
        self._click: tuple[float, float] | None = None  # a robot click for the next frame
        self.navigator = self._build_navigator()

    def _build_navigator(self) -> Navigator:
        p = self.params
        cfg = self.nav.nav_config(
            arrival_radius=p.arrival_radius,
            use_global=p.use_global,
            loop_targets=p.loop_targets,
            safety_filter=self.safety_filter,
        )
        planner = make_global_planner(p.alpha, p.use_global)
        escape = make_escape(p.controller, self.nav.rl_filter, self.nav.policy)
        nav = Navigator(planner, escape, cfg)
        nav.set_targets(self.targets)
        nav.set_waypoints(self.waypoints)
        return nav

    # -- operator actions (FramePipeline) -------------------------------------------------

    def select_robot(self, x: float, y: float) -> tuple[float, float]:
        if self._shape is None:
            raise SelectionError("no frame seen yet")
        h, w = self._shape
        if not (0.0 <= x < w and 0.0 <= y < h):
            raise SelectionError(f"click ({x:.0f}, {y:.0f}) is outside the {w}×{h} frame")
        self.perceiver.select_robot((x, y))
        self._click = (float(x), float(y))
        return (float(x), float(y))

    def set_targets(self, targets: list[tuple[float, float]]) -> None:
        self.targets = [(float(x), float(y)) for x, y in targets]
        self.navigator.set_targets(self.targets)

    def move_targets(self, targets: list[tuple[float, float]]) -> None:
        """Update moving targets' positions without resetting progress."""
        self.targets = [(float(x), float(y)) for x, y in targets]
        self.navigator.move_targets(self.targets)

    def set_waypoints(self, waypoints: list[tuple[float, float]]) -> None:
        self.waypoints = [(float(x), float(y)) for x, y in waypoints]
        self.navigator.set_waypoints(self.waypoints)

    def set_inflation(self, obstacle_id: int, delta: float) -> None:
        ids = {ob.id for ob in self._last.obstacles} if self._last is not None else set()
        if obstacle_id not in ids:
            raise UnknownObstacle(obstacle_id)
        self.perceiver.inflation[obstacle_id] = max(0.0, float(delta))

    def set_params(self, params: LoopParams) -> None:
        rebuild = _nav_key(params) != _nav_key(self.params)
        self.params = params
        self.perceiver.robot.radius = params.robot_radius  # R of every safety radius (Eq. 2)
        if rebuild:
            index = self.navigator.target_index
            self.navigator = self._build_navigator()
            self.navigator.target_index = min(index, len(self.targets))

    def reset_run(self) -> None:
        self.navigator.reset()

    def set_scale(self, um_per_px: float) -> None:
        self.perceiver.config = self.perceiver.config.model_copy(update={"um_per_px": um_per_px})

    # -- live segmentation (TunableSegmentation) -------------------------------------------

    def segmentation(self) -> SegmentationSettings:
        return settings_of(self.perceiver.config)

    def set_segmentation(self, settings: SegmentationSettings) -> None:
        self.perceiver.config = with_settings(self.perceiver.config, settings)

    def mask_tap(self) -> MaskTap:
        return self.perceiver.tap

    def threshold_level(self) -> int | None:
        return self.perceiver.level

    def set_speed_model(self, model: SpeedModel | None) -> None:
        self.fitted = model

    def assist(self, heading: float, speed: float) -> tuple[float | None, bool]:
        """The navigator's collision veto (:func:`planners.navigation.veto.veto`, its horizon)
        on a manual heading; the forecast speed is the fixed one if set, else the speed
        model's at ``speed`` × f, else (a real rig) the measured one, at least 1 px/frame."""
        perc = self._last
        if perc is None:
            return None, True
        obs = observation(perc, max(1.0, self._speed(perc, speed)))
        if obs is None:
            return None, True
        return veto(
            obs.robot, heading, obs.robot_speed, obs.centers, obs.velocities, obs.contact_radii,
            horizon=self.navigator.config.filter_horizon, box=obs.box(),
        )  # fmt: skip

    # -- one frame ----------------------------------------------------------------------

    def process(self, frame: Frame, active: bool) -> StepOutput:
        t0 = time.perf_counter()
        events: list[StepEvent] = []
        self._shape = (int(frame.image.shape[0]), int(frame.image.shape[1]))
        click, self._click = self._click, None
        selection = None if click is None else SelectionTelemetry(click=click)
        try:
            perc = self.perceiver.process(frame)
        except VisionError as exc:
            events.append(StepEvent(EventKind.VISION_ERROR, str(exc), Severity.WARNING))
            if click is not None:  # the click is dropped: say why, at the click
                selection = SelectionTelemetry(click=click, error=str(exc))
            perc = self.perceiver.process(frame)
        self._last = perc
        t1 = time.perf_counter()
        lost = perc.robot.state is RobotState.LOST
        if lost and not self._lost:
            lost_msg = "microrobot lost; coils off"
            events.append(StepEvent(EventKind.ROBOT_LOST, lost_msg, Severity.ERROR))
        self._lost = lost
        decision = self._navigate(perc) if active and not lost else None
        t2 = time.perf_counter()
        command = self._command(decision)
        if decision is not None:
            events += [_nav_event(name, message) for name, message in decision.events]
        draw = self._picture(frame, perc, decision)
        stage = dict(perc.timings)
        stage.update(perception=(t1 - t0) * 1e3, navigate=(t2 - t1) * 1e3, total=(t2 - t0) * 1e3)
        if decision is not None:
            stage.update(plan=decision.plan_ms, escape=decision.escape_ms)
        tel = telemetry(perc, decision, command, stage, self.fps, selection)
        finished = decision is not None and decision.mode is Mode.ARRIVED
        return StepOutput(command, draw, tel, events, lost, finished)

    def _speed(self, perc: Perception, fraction: float = 1.0) -> float:
        """The commanded speed v_m [px/frame] at ``fraction`` × f (a manual drive's speed):
        the fixed one if set, else the operator's fitted model (the Speed model wizard), else
        the rig's (the sim world's), else the measured one; at least 1 px/frame."""
        if self.robot_speed_px is not None:
            return self.robot_speed_px
        um_per_px = self.perceiver.config.um_per_px
        if self.fitted is not None and um_per_px:  # µm/s → px/frame at the camera's rate
            v = self.fitted.speed_um_s(self.params.frequency * fraction) / um_per_px / self.fps
            return max(1.0, v)
        if self.speed_model is not None:
            return max(1.0, self.speed_model(self.params.frequency * fraction))
        return max(1.0, perc.robot.window_speed)

    @property
    def perception(self) -> Perception | None:
        """The last frame's perception (None before the first frame)."""
        return self._last

    def observe(self, perc: Perception) -> NavObservation | None:
        """The navigator's input from ``perc`` (None while the robot is not tracked)."""
        return observation(perc, self._speed(perc), self.zone_buffer)

    def _navigate(self, perc: Perception) -> NavDecision | None:
        obs = self.observe(perc)
        return None if obs is None else self.navigator.step(obs)

    def _command(self, decision: NavDecision | None) -> FieldCommand:
        if decision is None or decision.heading is None:
            return FieldCommand.off()
        return FieldCommand.roll_toward(
            decision.heading, self.params.frequency, self.params.amplitude
        )

    def _picture(
        self, frame: Frame, perc: Perception, decision: NavDecision | None
    ) -> Callable[[], NDArray[np.uint8]]:
        """The function that draws the frame's picture (on the encoder thread) per ``view``."""
        if self.view is FrameView.RAW:
            return partial(raw_frame, frame.image, self.annotate_width)
        return partial(annotate, frame.image, perc, self._overlay(decision), self.annotate_width)

    def _overlay(self, decision: NavDecision | None) -> Overlay:
        plan = decision.plan if decision is not None else None
        path = plan.waypoints if plan is not None and plan.ok else None
        case = decision.case if decision is not None else None
        label = None if case in (None, EscapeCase.NONE) else str(case).replace("_", " ").upper()
        mode = {"mode": str(decision.mode)} if decision is not None else {}
        return Overlay(
            path=path,
            targets=self.targets or None,
            operator_waypoints=self.waypoints or None,
            case_label=label,
            extra_hud=mode,
            q_values=None if decision is None else decision.q_values,
            q_vetoed=() if decision is None else decision.q_vetoed,
        )


def _nav_event(name: str, message: str) -> StepEvent:
    """A navigator event in the event log; a name this version lacks keeps it in the message."""
    kind = EventKind.of_navigator(name)
    return StepEvent(kind, message if kind is not EventKind.NAVIGATION else f"{name}: {message}")


def build_pipeline(ctx: PipelineContext) -> VisionPipeline:
    """The product pipeline for ``parkour serve`` (``PARKOUR_PIPELINE`` default).

    Perception reports µm/px from the rig; R and the operator's navigator parameters come
    from the runner's :class:`LoopParams` through :meth:`VisionPipeline.set_params`, the
    navigator's settings and veto from the context (``parkour serve --params``).  The stream
    carries the raw frame.  On the simulated
    rig the commanded speed v_m follows the world's rolling model for the chosen frequency;
    on a real rig it is the robot's measured speed.
    """
    return VisionPipeline(
        perception=PerceptionConfig(um_per_px=ctx.um_per_px),
        speed_model=ctx.speed_model,
        annotate_width=ctx.stream_max_width,
        fps=ctx.fps,
        nav=ctx.nav,
        safety_filter=ctx.safety_filter,
        view=FrameView.RAW,  # the dashboard draws overlay and HUD (frontend/js/overlay.js, hud.js)
    )
