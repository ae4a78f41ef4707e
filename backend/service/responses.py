"""The REST response bodies (``/api``), one model per answer, so ``/openapi.json`` and ``/docs``
show every field.  They type the JSON the routes always sent; none renames a field.

Models refuse unknown fields: a value the backend starts to send without a field here is a
failing test, never an undocumented key.  Units: positions [px] in the camera image, times
[epoch s] unless named ``*_s`` (a duration [s]), rates [Hz], sizes [bytes].
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, JsonValue

from backend.loop.status import RunKind
from backend.messages import ExitStatus, RunState
from backend.service.protocol import Params, SpeedModelOut

Point = tuple[float, float]


class _Body(BaseModel):
    model_config = ConfigDict(extra="forbid")


# -- errors -------------------------------------------------------------------------------


class ErrorBody(_Body):
    """A refusal, with a one-line reason for the operator."""

    detail: str


class ValidationIssue(BaseModel):
    """One invalid input, as pydantic reports it (non-JSON values become text)."""

    type: str = Field(description="the error type, e.g. ``greater_than_equal``")
    loc: list[str | int] = Field(description="where: ``body``/``query``/``path``/``header``, …")
    msg: str
    input: JsonValue = None
    ctx: dict[str, JsonValue] | None = None


class ValidationErrorBody(_Body):
    """Invalid input: the list of issues for a malformed request, or a one-line reason for a
    well-formed one the loop cannot apply (a point outside the frame, no robot there)."""

    detail: str | list[ValidationIssue]


# -- control ------------------------------------------------------------------------------


class ProtocolSchema(BaseModel):
    """A JSON Schema (draft 2020-12) document: a ``oneOf`` of the ``/ws`` server messages,
    discriminated by ``op`` (``backend/service/protocol.py``)."""

    model_config = ConfigDict(extra="allow", populate_by_name=True)

    title: str
    one_of: list[dict[str, JsonValue]] = Field(alias="oneOf")
    discriminator: dict[str, JsonValue]
    defs: dict[str, dict[str, JsonValue]] = Field(alias="$defs")


class LeaseHolder(_Body):
    """Who holds the control lease (None: free), and since when [epoch s]; after a takeover,
    whom it displaced and the reason the taker gave."""

    holder: str | None
    since: float | None
    previous: str | None = Field(default=None, description="the holder a takeover displaced")
    reason: str | None = Field(default=None, description="the reason the holder gave")


class LeaseOut(LeaseHolder):
    """The lease, how long a silent holder keeps it [s], and how long this one has left [s]
    (None while free)."""

    ttl_s: float
    expires_in_s: float | None


class ParamsOut(Params):
    """The loop parameters: AGP strip factor α, robot radius R [px], arrival radius γ [px],
    rotating-field frequency f [Hz] and amplitude B0 [mT], escape controller, global planning
    on or off, looping over the targets; and the lost frames that fail a run."""

    lost_robot_frames: int


class StateOut(_Body):
    """The runner's status (the ``op: state`` message of ``/ws`` without its envelope), the
    lease, whether the operator's state is being saved, the caller's identity, the rig's
    description and its scale [µm/px]."""

    state: RunState
    run_id: int | None
    estop: bool = Field(description="the E-stop latch")
    robot: Point | None = Field(description="the selected robot's centre [px]")
    targets: list[Point] = Field(description="in visiting order [px]")
    waypoints: list[Point] = Field(description="operator waypoints [px]")
    inflation: dict[str, float] = Field(description="extra margin δ [px] by obstacle id")
    params: Params
    lost_robot_frames: int
    seq: int = Field(description="the last processed frame (-1: none yet)")
    fps: float = Field(description="the loop's measured rate [Hz]")
    camera_ok: bool
    coils_ok: bool
    coils_active: bool = Field(description="the last command drives the coils (not zero)")
    recording_ok: bool
    recording_error: str | None
    last_error: str | None
    frame_size: tuple[int, int] | None = Field(description="(width, height) [px]")
    lease: LeaseHolder
    operator_state_saved: bool = Field(
        description="the last save of targets, waypoints, inflation, robot and parameters "
        "(kept across restarts) succeeded"
    )
    operator_state_error: str | None = Field(description="why not, while it failed")
    you: str = Field(description="the caller's identity (token name or ``id@host``)")
    rig: dict[str, JsonValue] = Field(
        description="the rig's description (kind, scene or config, pipeline), as the rig sets it"
    )
    um_per_px: float | None = Field(
        description="image scale [µm/px] (the operator's, else the rig's)"
    )
    objective: str | None = Field(
        default=None, description="the objective preset that set the scale (None: by hand)"
    )
    speed_model: SpeedModelOut | None = Field(
        default=None, description="the fitted speed model in use (None: the rig's own)"
    )


class RobotOut(_Body):
    """The selected robot's centre [px]."""

    robot: Point


class TargetsOut(_Body):
    """The targets, in visiting order [px]."""

    targets: list[Point]


class WaypointsOut(_Body):
    """The operator waypoints, in order [px]."""

    waypoints: list[Point]


class InflationOut(_Body):
    """The obstacle's extra safety margin δ(i) [px], as set."""

    obstacle: int
    delta: float


class EstopOut(_Body):
    """Whether the E-stop is latched after this request."""

    estop: bool


# -- runs ---------------------------------------------------------------------------------


class RunStarted(_Body):
    run_id: int


class RunStopped(_Body):
    """The run was asked to stop; it ends ``abort`` with the operator's name as reason."""

    run_id: int
    stopped: Literal[True]


class RunStateOut(_Body):
    """The runner's state after a pause or resume."""

    state: RunState


class RunRecord(_Body):
    """A run: when it started and ended [epoch s], how it ended (``running`` until then) and
    why, what it started with, and whether everything it produced was recorded."""

    id: int
    started_at: float
    ended_at: float | None
    status: Literal["running"] | ExitStatus
    reason: str | None
    params: dict[str, JsonValue] = Field(
        description="the loop parameters at the start, as the recording version named them"
    )
    rig: dict[str, JsonValue] = Field(description="the rig's description at the start")
    software_version: str
    targets: list[Point] = Field(description="at the start [px]")
    waypoints: list[Point] = Field(description="at the start [px]")
    operator: str | None
    n_frames: int = Field(description="telemetry rows, counted when the run ended")
    recording: Literal["ok", "degraded"]
    pinned: Literal[0, 1] = Field(description="1: retention never deletes the run")
    note: str | None
    kind: RunKind = Field(description="who drove: the navigator (auto) or the operator (manual)")
    tags: list[str] = Field(default=[], description="the operator's labels, editable any time")
    protocol_id: int | None = Field(default=None, description="the protocol it is a trial of")
    protocol_trial: int | None = Field(default=None, description="its trial index, from 0")
    protocol_repeat: int | None = Field(default=None, description="its repeat index, from 0")


class RunOut(RunRecord):
    """A run and the telemetry rows stored for it so far."""

    n_telemetry: int


class RunDeleted(_Body):
    run_id: int
    deleted: Literal[True]
    freed_bytes: int = Field(description="disk space freed [bytes]")


class RunAnnotated(_Body):
    """A run's note and tags after an edit."""

    run_id: int
    note: str | None
    tags: list[str]


class RunPinned(_Body):
    run_id: int
    pinned: bool


class _Segment(_Body):
    run_id: int
    idx: int = Field(description="the segment's index in the run, from 0")
    first_seq: int
    last_seq: int
    n_frames: int
    fps: float = Field(description="[Hz]")
    width: int = Field(description="[px]")
    height: int = Field(description="[px]")
    codec: str | None = Field(description="h264, mp4v or vp80 (None: filed before codecs were)")


class VideoSegment(_Segment):
    """A finalised (playable) segment: its frame-sequence range, rate, size, and file."""

    status: Literal["finalised"]
    plays_in_browser: bool = Field(description="H.264 or VP8: a <video> element plays it")
    url: str
    filename: str = Field(description="its download name, e.g. run-000012.mp4")


class UnfinishedSegment(_Segment):
    """A segment still being written, or left unreadable by a crash (no file to fetch)."""

    status: Literal["recording", "unreadable"]


class VideoManifest(_Body):
    run_id: int
    segments: list[VideoSegment]
    unfinished: list[UnfinishedSegment]


class FramesManifest(_Body):
    """The run's archived stream frames: count, seq range, capture times [epoch s], measured
    rate [Hz] (None for a single frame), newest size [px], archive size [bytes]; each frame
    at ``url`` with ``{seq}`` filled in."""

    run_id: int
    count: int
    first_seq: int
    last_seq: int
    t_first: float
    t_last: float
    fps: float | None
    width: int
    height: int
    bytes: int
    url: str


class EmptyFramesManifest(_Body):
    """A run whose frame archive holds no frame yet."""

    run_id: int
    count: Literal[0]
    first_seq: None
    last_seq: None
    fps: None
    url: str
