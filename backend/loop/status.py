"""Runner state (cf. pymmcore-plus ``mda/_runner.py``): a str-Enum and a frozen status snapshot,
plus the small protocol through which the runner reports frames, events and state."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from enum import StrEnum
from typing import Any, Protocol

from backend.loop.contract import AnnotatedImage, LoopParams, SpeedModel
from backend.messages import Event, RunState
from backend.telemetry import TelemetryMessage
from hardware.protocols import FieldCommand, Frame

Point = tuple[float, float]


#: Allowed state changes (a state may always stay what it is).
TRANSITIONS: dict[RunState, frozenset[RunState]] = {
    RunState.IDLE: frozenset({RunState.RUNNING, RunState.ERROR}),
    RunState.RUNNING: frozenset(
        {RunState.PAUSED, RunState.STOPPING, RunState.IDLE, RunState.ERROR}
    ),
    RunState.PAUSED: frozenset(
        {RunState.RUNNING, RunState.STOPPING, RunState.IDLE, RunState.ERROR}
    ),
    RunState.STOPPING: frozenset({RunState.IDLE, RunState.ERROR}),
    RunState.ERROR: frozenset({RunState.IDLE}),
}
ACTIVE = frozenset({RunState.RUNNING, RunState.PAUSED, RunState.STOPPING})


class RunKind(StrEnum):
    """Who drives the coils in a run: the navigator (``auto``) or the operator (``manual``:
    the pipeline still perceives and tracks, the command is the operator's latest unexpired
    one, :class:`backend.loop.safety.Deadman`)."""

    AUTO = "auto"
    MANUAL = "manual"


#: The rig's limits on every command, auto or manual (the REST ``ParamsIn`` bounds).
MAX_FREQUENCY_HZ = 100.0
MAX_AMPLITUDE_MT = 20.0


@dataclass(frozen=True, slots=True)
class ManualCommand:
    """The operator's manual command: heading θ [rad] (image plane, from +x toward +y),
    ``speed`` the fraction 0..1 of the run's frequency f, who sent it, when it was refreshed
    and expires [monotonic s], and whether the navigator's collision veto assists it
    (:meth:`backend.loop.contract.FramePipeline.assist`)."""

    heading: float
    speed: float
    client: str | None
    t: float
    expires: float
    assist: bool = False

    def field(self, params: LoopParams) -> FieldCommand:
        """The coil command, clamped to the rig's limits: f = speed·f (0 < f ≤
        ``MAX_FREQUENCY_HZ``), B0 ≤ ``MAX_AMPLITUDE_MT``, θ wrapped to [−π, π]; a zero speed
        (or a non-finite value) is off."""
        speed = min(max(self.speed, 0.0), 1.0) if math.isfinite(self.speed) else 0.0
        values = (self.heading, params.frequency, params.amplitude)
        if speed == 0.0 or not all(math.isfinite(v) for v in values):
            return FieldCommand.off()
        frequency = min(max(speed * params.frequency, 0.0), MAX_FREQUENCY_HZ)
        amplitude = min(max(params.amplitude, 0.0), MAX_AMPLITUDE_MT)
        heading = math.remainder(self.heading, 2.0 * math.pi)
        return FieldCommand.roll_toward(heading, frequency, amplitude)


class IllegalTransition(RuntimeError):
    """A state change the table does not allow: a bug in the runner, never an operator error."""


def check_transition(old: RunState, new: RunState) -> None:
    if new != old and new not in TRANSITIONS[old]:
        raise IllegalTransition(f"runner state {old} cannot become {new}")


@dataclass(frozen=True, slots=True)
class RunnerStatus:
    """An immutable snapshot handed to observers and to ``GET /api/state``."""

    state: RunState = RunState.IDLE
    run_id: int | None = None
    estop: bool = False
    robot: Point | None = None
    targets: tuple[Point, ...] = ()
    waypoints: tuple[Point, ...] = ()
    inflation: tuple[tuple[int, float], ...] = ()
    params: LoopParams = LoopParams()
    lost_robot_frames: int = 25
    seq: int = -1
    fps: float = 0.0
    camera_ok: bool = True
    coils_ok: bool = True
    coils_active: bool = False  # the last command sent drives the coils (not zero/off)
    recording_ok: bool = True  # every write of telemetry, events, frames and video succeeds
    recording_error: str | None = None  # why not, while ``recording_ok`` is False
    last_error: str | None = None
    frame_size: tuple[int, int] | None = None  # (width, height) [px]
    um_per_px: float | None = None  # the image scale [µm/px] (None: unknown)
    objective: str | None = None  # the objective preset that set the scale (None: by hand)
    speed_model: SpeedModel | None = None  # the fitted speed model in use (None: the rig's)

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["state"] = str(self.state)
        out["params"]["controller"] = str(self.params.controller)
        out["inflation"] = {str(k): v for k, v in self.inflation}
        return out


@dataclass(frozen=True, slots=True)
class RunnerConfig:
    """Safety thresholds and what every run record carries."""

    lost_robot_frames: int = 25
    camera_timeout_s: float = 1.0
    stale_frame_s: float = 0.25
    params: LoopParams = LoopParams()  # applied to the pipeline when the worker starts
    monotonic_clock: bool = True  # False: frames carry simulated time, staleness unmeasurable
    rig: dict[str, Any] = field(default_factory=dict)
    software_version: str = "unknown"
    um_per_px: float | None = None  # the image scale at start [µm/px]
    objective: str | None = None  # the objective preset that gave it (None: none)
    speed_model: SpeedModel | None = None  # the fitted speed model at start (None: the rig's)
    #: the rig's coil model: a field command → peak current of the x, y and z pairs [A]
    coil_currents: Callable[[FieldCommand], tuple[float, float, float]] | None = None


class ActionRejected(Exception):
    """An operator action that conflicts with the runner's state (HTTP 409)."""


class RunnerObserver(Protocol):
    """Receives everything the runner produces; every method must return quickly."""

    def on_frame(self, image: AnnotatedImage, frame: Frame, message: TelemetryMessage) -> None:
        """One processed frame and its telemetry message (``op: telemetry``); ``image`` is the
        annotated frame or the function drawing it (:func:`backend.loop.contract.drawn`;
        resolve it off the control thread, at most once per frame)."""

    def on_event(self, event: Event) -> None:
        """A stored event (safety, run lifecycle, pipeline, control)."""

    def on_state(self, status: RunnerStatus) -> None:
        """A new status snapshot."""

    def on_run(self, run_id: int | None) -> None:
        """A run started (``run_id``) or ended (``None``): start or stop recording."""


class NullObserver:
    """Observer that discards everything (headless use and tests)."""

    def on_frame(self, image: AnnotatedImage, frame: Frame, message: TelemetryMessage) -> None:
        return None

    def on_event(self, event: Event) -> None:
        return None

    def on_state(self, status: RunnerStatus) -> None:
        return None

    def on_run(self, run_id: int | None) -> None:
        return None
