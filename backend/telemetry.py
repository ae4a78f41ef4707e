"""Per-frame telemetry as one versioned type, shared by every part that touches it.

The pipeline reports a :class:`FrameTelemetry` for each frame; the runner wraps it in a
:class:`TelemetryMessage` (its own fields: frame ``seq``, capture time, run, state, staleness,
loop rate).  That message is what ``/ws`` streams (``op: telemetry``), what the store files
(less the envelope, :data:`NOT_RECORDED`; the per-frame lists, :data:`OVERLAY_FIELDS`, apart),
what ``GET /api/runs/{id}/telemetry.csv`` flattens to columns (less those lists), what
``GET /api/runs/{id}/telemetry/{seq}`` gives the replay and what the store gives back.  ``v``
is the format version: a field's meaning never changes within one version; a new field with a
default does not need a new one.

Units: positions [px] in the camera image, velocities [px/frame], angles [rad], frequencies
[Hz], field amplitudes [mT], times [ms] per stage and [epoch s] for the capture time.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from backend.messages import RunState
from backend.vision.types import RobotState
from planners.escape.types import EscapeCase
from planners.navigation.types import Mode
from planners.types import PlanStatus

TELEMETRY_VERSION: Literal[1] = 1

Point = tuple[float, float]


class _Frozen(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class RobotTelemetry(_Frozen):
    """The tracked microrobot: centre [px] (None before selection) and the α–β filter's
    velocity [px/frame]."""

    x: float | None = None
    y: float | None = None
    vx: float = 0.0
    vy: float = 0.0


class CoilTelemetry(_Frozen):
    """The rotating-field command sent this frame: heading α and tilt β [rad], rotation
    frequency f [Hz] and amplitude B0 [mT] (Eq. 1)."""

    alpha: float
    beta: float
    frequency: float
    amplitude: float


class CoilCurrents(_Frozen):
    """Peak current [A] of the Helmholtz pair on each image axis over one rotation, for the
    field the coils hold this frame, through the rig's coil model (Table S3, or the
    measured mT/A; :meth:`hardware.magnetics.helmholtz.HelmholtzRig.axis_currents`)."""

    x: float
    y: float
    z: float


class ObstacleTelemetry(_Frozen):
    """One tracked obstacle: stable track id, centre [px] and physical radius ½·d [px]."""

    id: int
    center: Point
    radius: float


class ZoneTelemetry(_Frozen):
    """The safety zone that put the robot in escape: centre [px], safety radius
    r_i = ½·d_i + R + δ_i [px] (Eq. 2; a grid cell's ½·√2·g + R + δ_i) and the track id of the
    obstacle it belongs to."""

    center: Point
    radius: float
    obstacle_id: int


#: The DQN's nine actions in order: stay, then a heading of 0°, 45°, …, 315° [deg] in image
#: axes (x right, y down), as :data:`models.escape_env.DIRECTIONS`.
RL_ACTIONS = 9


class PolicyTelemetry(_Frozen):
    """What the learned escape controller weighed on a frame it steered (paper "RL-based
    escape", Fig. 5): Q_θ of each of its :data:`RL_ACTIONS` actions, and which of them its
    one-frame collision filter left allowed; the action taken is the allowed one of highest Q
    (stay when none is)."""

    q: tuple[float, ...] = Field(min_length=RL_ACTIONS, max_length=RL_ACTIONS)
    allowed: tuple[bool, ...] = Field(min_length=RL_ACTIONS, max_length=RL_ACTIONS)


class SelectionTelemetry(_Frozen):
    """A robot selection tried on this frame: the operator's click [px] and, when it failed,
    the reason (None: the robot is tracked from this frame on)."""

    click: Point
    error: str | None = None


class FrameTelemetry(_Frozen):
    """What the pipeline reports for one frame (:attr:`backend.loop.contract.StepOutput.telemetry`).

    ``speed_um_s`` is None while the scale [µm/px] is unknown; ``mode`` and ``case`` are the
    navigator's (Algorithm 1) and the escape controller's (Algorithm 5 / the DQN); ``target``
    and ``distance`` [px] the current target, ``steer_point`` [px] the point steered at,
    ``plan_status`` this frame's AGP outcome, ``vetoed`` whether the collision veto changed
    the heading; ``command`` is ``"off"`` while the coils are at zero.  ``stage_ms`` holds
    the per-stage times [ms] (perception stages, plan, escape, total; the runner adds
    ``pipeline`` and ``coils``).

    For the client's overlay (the stream carries the raw frame): ``path`` is this frame's AGP
    plan [px], robot → target (empty without a valid plan; filed with the obstacles for the
    replay, :data:`OVERLAY_FIELDS`),
    ``escape_zone`` the zone that triggered the escape case (None outside escape or when the
    image border did), ``selection`` the outcome of a robot click processed on this frame,
    ``policy`` the DQN's Q-values while it steers (None otherwise)."""

    v: Literal[1] = TELEMETRY_VERSION
    robot_state: RobotState = RobotState.UNSELECTED
    robot: RobotTelemetry | None = None
    speed_px_frame: float | None = None
    speed_um_s: float | None = None
    mode: Mode = Mode.IDLE
    case: EscapeCase | None = None
    target: Point | None = None
    target_index: int | None = None
    distance: float | None = None
    steer_point: Point | None = None
    plan_status: PlanStatus | None = None
    vetoed: bool = False
    command: CoilTelemetry | Literal["off"] = "off"
    n_obstacles: int = 0
    obstacles: tuple[ObstacleTelemetry, ...] = ()
    stage_ms: dict[str, float] = Field(default_factory=dict)
    path: tuple[Point, ...] = ()
    escape_zone: ZoneTelemetry | None = None
    selection: SelectionTelemetry | None = None
    policy: PolicyTelemetry | None = None

    @property
    def robot_xy(self) -> Point | None:
        """The robot's centre [px], when it is tracked."""
        r = self.robot
        return None if r is None or r.x is None or r.y is None else (r.x, r.y)


class TelemetryMessage(FrameTelemetry):
    """One processed frame as streamed (``op: telemetry``) and filed: the pipeline's report
    and the runner's fields.  ``t_capture`` [epoch s] is when the camera took the frame,
    ``stale`` that it was older than the runner's limit, ``lost_frames`` how many frames in a
    row the robot has been lost, ``fps`` the loop rate [Hz]; ``run_id`` is None outside a
    run.  ``currents`` are the coil pairs' peak currents [A] for the field the coils hold
    (a field test's too), None on a rig without a coil model.  A frame filed before obstacles
    were filed comes back with none."""

    op: Literal["telemetry"] = "telemetry"
    seq: int
    t_capture: float
    run_id: int | None
    state: RunState
    stale: bool
    lost_frames: int
    fps: float
    currents: CoilCurrents | None = None


#: Fields streamed to clients but not filed per frame: the envelope (``seq`` and
#: ``t_capture`` are the row's own columns).
NOT_RECORDED = frozenset({"op", "seq", "t_capture"})
#: Per-frame lists filed apart from the rest of the row (the store's ``overlay`` column), for
#: the replay's overlays: the obstacles (the safety zones, about 50 bytes each) and the planned
#: path where the version has one.  The CSV export never reads them, so they cost it nothing.
OVERLAY_FIELDS = frozenset({"obstacles", "path"})
