"""The contract between the worker runner and the per-frame pipeline.

The pipeline (vision → navigator → field command → annotation) is written once and used by
the web runner and by the headless scenario runner alike.  The runner owns threads, timing,
safety and persistence; the pipeline owns everything that happens to one frame.  Operator
actions reach the pipeline only between cycles, on the worker thread, so neither side locks.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from backend.messages import EventKind, Severity
from backend.telemetry import FrameTelemetry
from backend.vision.tuning import MaskTap, SegmentationSettings
from hardware.protocols import FieldCommand, Frame
from planners.navigation.replan import ReplanPolicy
from planners.navigation.types import NavConfig


class Controller(StrEnum):
    """Local escape controller choice (``none`` = AGP only)."""

    NONE = "none"
    RULE = "rule"
    RL = "rl"


@dataclass(frozen=True, slots=True)
class LoopParams:
    """Operator-tunable parameters; bounds are enforced by the REST layer.

    ``alpha`` AGP strip factor, ``robot_radius`` R [px], ``arrival_radius`` γ [px],
    ``frequency`` rotating-field frequency f [Hz], ``amplitude`` B0 [mT].
    """

    alpha: float = 6.0
    robot_radius: float = 25.0
    arrival_radius: float = 20.0
    frequency: float = 35.0
    amplitude: float = 2.0
    controller: Controller = Controller.RULE
    use_global: bool = True
    loop_targets: bool = False


@dataclass(frozen=True, slots=True)
class NavSettings:
    """The navigator settings of the product loop (``parkour serve``) and of ``parkour sim``,
    product defaults first, so that what ``parkour sim`` measures is what the operator runs.

    ``replan_every`` [frames] a valid plan may be kept (1 = replan every frame, the paper);
    ``plan_window`` [px] plans around zones within that distance only (None = every zone, the
    paper); ``frame_budget_ms`` [ms of thread CPU time] per navigator step (None = unbounded,
    the paper; 10 ms since issue 15: the phantoms and 100 Fig. 6A seeds keep every
    collision-free arrival, docs/benchmarks.md "Issue 15: the tails"); ``rl_filter`` the DQN
    controller's one-step collision filter (off = the paper's greedy policy); ``policy`` the
    DQN controller's weights file (None = the shipped model, ``models/escape_dqn.npz``).
    :meth:`paper` is the paper's exact setting.
    """

    replan_every: int = 10
    plan_window: float | None = 600.0
    frame_budget_ms: float | None = 10.0
    rl_filter: bool = True
    policy: str | None = None

    def nav_config(
        self, *, arrival_radius: float, use_global: bool, loop_targets: bool, safety_filter: bool
    ) -> NavConfig:
        """The navigator's settings: these, with the run's arrival radius γ [px], global or
        local-only mode, loop-targets mode and collision veto; the rest are its defaults."""
        return NavConfig(
            arrival_radius=arrival_radius,
            use_global=use_global,
            loop_targets=loop_targets,
            safety_filter=safety_filter,
            plan_window=self.plan_window,
            replan=ReplanPolicy(replan_every=self.replan_every),
            frame_budget_ms=self.frame_budget_ms,
        )

    @classmethod
    def paper(cls) -> NavSettings:
        return cls(replan_every=1, plan_window=None, frame_budget_ms=None, rl_filter=False)


@dataclass(frozen=True, slots=True)
class SpeedModel:
    """The robot's rolling model, fitted on the rig (paper Fig. 8D): v = κ · 2πR · f_eff
    [µm/s] with f_eff = f below the step-out frequency f_so [Hz] and f − √(f² − f_so²) above
    it (Adler), for a bead of radius R [µm]; the same model as the simulator's
    (:func:`hardware.sim.robot.rolling_speed`) and the fit's
    (:func:`backend.characterise.speed_model.model_speed`).  ``fitted_at`` [epoch s]."""

    kappa: float
    step_out_hz: float
    radius_um: float
    fitted_at: float = 0.0

    def speed_um_s(self, frequency_hz: float) -> float:
        """Rolling speed [µm/s] at ``frequency_hz`` [Hz]."""
        f, fso = abs(frequency_hz), self.step_out_hz
        f_eff = f if f <= fso else f - math.sqrt(f * f - fso * fso)
        return self.kappa * 2.0 * math.pi * self.radius_um * f_eff


class OperatorError(Exception):
    """An operator request the loop cannot honour, with a reason for the operator.  Only these
    (and :class:`backend.loop.status.ActionRejected`) become 4xx answers; any other exception
    is a defect, answered 500 with its traceback logged."""


class SelectionError(OperatorError):
    """An operator click that selects nothing (outside the frame, or no blob near it)."""


class UnknownObstacle(OperatorError):
    """No obstacle with that id in the latest frame (HTTP 404)."""

    def __init__(self, obstacle_id: int) -> None:
        super().__init__(f"unknown obstacle id {obstacle_id}: not in the latest frame")
        self.obstacle_id = obstacle_id


class InvalidEdit(OperatorError):
    """An edit that does not fit the current data, e.g. a target index that does not exist or
    an order that is not a permutation (HTTP 422)."""


@dataclass(frozen=True, slots=True)
class StepEvent:
    """Something the operator should see in the event log."""

    kind: EventKind
    message: str
    severity: Severity = Severity.INFO


#: An annotated BGR frame, or the function that draws it (called off the control thread).
AnnotatedImage = NDArray[np.uint8] | Callable[[], NDArray[np.uint8]]


def drawn(image: AnnotatedImage) -> NDArray[np.uint8]:
    """The frame itself: ``image`` if it is one, else what the drawing function returns."""
    return image() if callable(image) else image


@dataclass(slots=True)
class StepOutput:
    """Everything one frame produced.

    ``command`` drives the coils (``FieldCommand.off()`` when holding or idle); ``robot_lost``
    tells the runner to zero the coils; ``finished`` that every target was reached.
    ``telemetry`` is the frame's :class:`~backend.telemetry.FrameTelemetry` (robot, mode,
    case, target, distance, command, obstacles, stage times, ...).  ``annotated`` is the BGR
    frame with overlays, or a function drawing it: the runner drives the coils first and the
    stream encoder draws it on its own thread, so drawing is never on the control path
    (:meth:`image` resolves it).
    """

    command: FieldCommand
    annotated: AnnotatedImage
    telemetry: FrameTelemetry
    events: list[StepEvent] = field(default_factory=list)
    robot_lost: bool = False
    finished: bool = False

    def image(self) -> NDArray[np.uint8]:
        """The annotated frame (drawn on first call, then kept)."""
        self.annotated = drawn(self.annotated)
        return self.annotated


class FramePipeline(Protocol):
    """The per-frame pipeline.  All methods are called on the worker thread."""

    def process(self, frame: Frame, active: bool) -> StepOutput:
        """Perceive, plan and annotate one frame; ``active`` is False when no run is going
        (the live view still streams and the command must be off)."""
        ...

    def select_robot(self, x: float, y: float) -> tuple[float, float]:
        """Select the microrobot by an operator click [px]; raises SelectionError."""
        ...

    def set_targets(self, targets: list[tuple[float, float]]) -> None: ...

    def set_waypoints(self, waypoints: list[tuple[float, float]]) -> None: ...

    def set_inflation(self, obstacle_id: int, delta: float) -> None:
        """Per-obstacle inflation δ(i) [px] keyed by stable track id; raises KeyError."""
        ...

    def set_params(self, params: LoopParams) -> None: ...

    def reset_run(self) -> None:
        """Forget run progress (target index, escape state) before a new run."""
        ...

    def set_scale(self, um_per_px: float) -> None:
        """The image scale [µm/px] the telemetry's µm/s uses from the next frame on."""
        ...

    def set_speed_model(self, model: SpeedModel | None) -> None:
        """The fitted speed model the navigator's v_m follows from the next frame on (None:
        the rig's own, as built)."""
        ...

    def assist(self, heading: float, speed: float) -> tuple[float | None, bool]:
        """A manual heading [rad] at ``speed`` (fraction 0..1 of f) through the collision
        veto on the last frame's perception: (the heading to drive, None to hold; whether
        the veto changed it).  No tracked robot: hold."""
        ...


@runtime_checkable
class TunableSegmentation(Protocol):
    """A pipeline whose segmentation the operator tunes while it runs (issue #17 item 4;
    :class:`backend.loop.pipeline.VisionPipeline` is one, the oracle pipelines are not)."""

    def segmentation(self) -> SegmentationSettings:
        """The settings now (any thread: one reference read)."""
        ...

    def set_segmentation(self, settings: SegmentationSettings) -> None:
        """Segment with ``settings`` from the next frame on (the worker thread, between
        cycles)."""
        ...

    def mask_tap(self) -> MaskTap:
        """Where the frames' masks are handed to a viewer who asked for them."""
        ...

    def threshold_level(self) -> int | None:
        """The last frame's global threshold [gray level] (None: adaptive, HSV, no frame)."""
        ...


@dataclass(frozen=True, slots=True)
class PipelineContext:
    """What a pipeline factory may use: frame size (W, H) [px], scale [µm/px], frame rate [Hz],
    the stream's width cap [px], and on the simulated rig its speed model (rotation frequency
    [Hz] → rolling speed [px/frame]) and its world (both ``None`` on a real rig).  The world
    is an opaque ``object`` here: the loop never depends on the simulator; only composition
    roots and test doubles narrow it.  ``nav`` and ``safety_filter`` (the collision veto) are
    the navigator's settings (``parkour serve --params``)."""

    frame_size: tuple[int, int]
    um_per_px: float
    fps: float
    stream_max_width: int
    speed_model: Callable[[float], float] | None = None
    world: object | None = None
    nav: NavSettings = NavSettings()
    safety_filter: bool = True


PipelineFactory = Callable[[PipelineContext], FramePipeline]
