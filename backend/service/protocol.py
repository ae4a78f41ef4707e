"""The WebSocket protocol (``/ws``) as types: every JSON text message the server sends, one
model per ``op`` (cf. foxglove ws-protocol), and the JSON Schema published at
``GET /api/protocol.schema.json`` and in ``docs/protocol.schema.json``.

Binary messages are frames: a ``<BIdd`` header (opcode 1, seq, t_capture, t_sent [epoch s])
then the JPEG.  ``serverInfo`` describes them.  Models forbid unknown fields; the telemetry
message is :class:`backend.telemetry.TelemetryMessage`, the one per-frame type that the
store and the CSV export share, versioned by its ``v``.  Units: positions [px], times
[epoch s], rates [Hz].
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, TypeAdapter

from backend.experiments.progress import ProtocolProgress
from backend.messages import EventData, EventKind, RunState, Severity
from backend.telemetry import TelemetryMessage

PROTOCOL: Literal["parkour-ws"] = "parkour-ws"
VERSION = 1


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class Size(_Strict):
    width: int
    height: int


class FrameLayout(_Strict):
    opcode: int
    header: str
    fields: list[str]


class Binary(_Strict):
    frame: FrameLayout


class ServerInfo(_Strict):
    """Sent once on connect: the rig, the frame and stream sizes, the binary frame layout."""

    op: Literal["serverInfo"]
    protocol: Literal["parkour-ws"]
    version: int
    rig: str
    frame: Size
    stream: Size
    um_per_px: float
    fps: float
    binary: Binary
    token_required: bool


class Params(_Strict):
    alpha: float
    robot_radius: float
    arrival_radius: float
    frequency: float
    amplitude: float
    controller: Literal["none", "rule", "rl"]
    use_global: bool
    loop_targets: bool


class SpeedModelOut(_Strict):
    """A rolling speed model (paper Fig. 8D): slope κ [-], step-out frequency f_so [Hz], bead
    radius R [µm] (v = κ·2πR·f below f_so, Adler above), and when it was fitted [epoch s]."""

    kappa: float
    step_out_hz: float
    radius_um: float
    fitted_at: float = 0.0


class State(_Strict):
    """The runner's status snapshot, sent when anything but the per-frame fields changes."""

    op: Literal["state"]
    t: float
    state: RunState
    run_id: int | None
    estop: bool
    robot: tuple[float, float] | None
    targets: list[tuple[float, float]]
    waypoints: list[tuple[float, float]]
    inflation: dict[str, float]
    params: Params
    lost_robot_frames: int
    seq: int
    fps: float
    camera_ok: bool
    coils_ok: bool
    coils_active: bool
    recording_ok: bool
    recording_error: str | None
    last_error: str | None
    frame_size: tuple[int, int] | None
    um_per_px: float | None  # the image scale [µm/px] (PUT /api/camera/scale), None: the rig's
    objective: str | None = None  # the objective preset that set it (None: by hand, the rig's)
    speed_model: SpeedModelOut | None = None  # the fitted speed model in use (None: the rig's)


class Lease(_Strict):
    """The control lease changed hands (``holder`` None: free).  After a takeover,
    ``previous`` is the operator it displaced and ``reason`` what the taker gave (None when
    none was given), so the displaced operator can be told who took control and why."""

    op: Literal["lease"]
    t: float
    holder: str | None
    since: float | None
    previous: str | None = None
    reason: str | None = None


class EventMessage(_Strict):
    """One stored event (:class:`backend.messages.Event`)."""

    op: Literal["event"]
    id: int
    run_id: int | None
    t: float
    kind: EventKind
    severity: Severity
    message: str
    client: str | None
    data: EventData | None


class SpeedSampleOut(_Strict):
    """One step of a speed sweep: frequency [Hz], heading [rad], speed [µm/s], frames fitted."""

    frequency_hz: float
    heading: float
    speed_um_s: float
    frames: int


class SpeedFitOut(_Strict):
    """The sweep's fit: κ [-], f_so [Hz], top speed v(f_so) [µm/s], RMS residual [µm/s], n,
    and the standard errors of κ [-] and f_so [Hz] (None: the samples cannot tell)."""

    kappa: float
    step_out_hz: float
    top_speed_um_s: float
    rms_um_s: float
    n: int
    kappa_se: float | None = None
    step_out_se_hz: float | None = None


class SpeedCalibration(_Strict):
    """The speed-model wizard (``/api/calibration/speed``), pushed at each change: its phase
    (``running`` a sweep, ``fitted`` waiting for Accept or Discard, ``failed`` with the
    reason), the sweep asked for, the steps measured so far, the fit, the model in use (None:
    the rig's own) and the paper's Fig. 8D model to compare with."""

    op: Literal["speedCalibration"]
    t: float
    phase: Literal["idle", "running", "fitted", "failed"]
    frequencies_hz: list[float]
    amplitude_mt: float
    radius_um: float
    samples: list[SpeedSampleOut]
    fit: SpeedFitOut | None
    error: str | None
    client: str | None
    model: SpeedModelOut | None
    reference: SpeedModelOut


class ProtocolMessage(_Strict):
    """A protocol's progress (``GET /api/protocols/{id}``'s ``progress``): on every change
    of its state or attempts, and at least once a second while a trial runs or rests (a
    characterisation: at each step and leg)."""

    op: Literal["protocol"]
    progress: ProtocolProgress


class Pong(_Strict):
    """The answer to a client's ``{"op": "ping"}``."""

    op: Literal["pong"]
    t: float


Message = Annotated[
    ServerInfo
    | State
    | Lease
    | EventMessage
    | TelemetryMessage
    | SpeedCalibration
    | ProtocolMessage
    | Pong,
    Field(discriminator="op"),
]
MESSAGE: TypeAdapter[Message] = TypeAdapter(Message)


def protocol_schema() -> dict[str, Any]:
    """The JSON Schema of every server message (a ``oneOf`` keyed by ``op``)."""
    schema = MESSAGE.json_schema()
    schema["title"] = f"{PROTOCOL} v{VERSION}: server messages on /ws"
    return schema
