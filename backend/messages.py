"""The typed messages every part of the backend shares: event kinds, severities, how a run
ends, the runner's state, and the event record itself (cf. bluesky's ``run_stop`` document
and pymmcore-plus' ``FinishReason``).  The enums are ``StrEnum``s, so they are stored, sent
and compared as their plain string values; an unknown kind is a ``ValueError`` at the
boundary, never a silent typo.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from typing import Protocol

from pydantic import JsonValue


class RunState(StrEnum):
    """The runner's state; every change goes through ``Runner._set_state``, which checks it
    against :data:`backend.loop.status.TRANSITIONS`::

                   start_run               stop_run
        ┌──────┐ ────────────► ┌─────────┐ ──────────► ┌──────────┐
        │ idle │ ◄──────────── │ running │             │ stopping │
        └──────┘   run ends    └─────────┘   ┌───────► └──────────┘
          ▲ ▲ ▲               pause │  ▲ resume  │ stop_run   │
          │ │ │                     ▼  │         │            │
          │ │ │   run ends     ┌────────┐ ───────┘            │
          │ │ └─────────────── │ paused │                     │
          │ │                  └────────┘                     │
          │ └─────────────────── run ends ────────────────────┘
          │
        ┌───────┐  next cycle        any state ── loop exception ──► error
        │ error │ ─────────────► idle
        └───────┘

    "Run ends" is every exit: success, operator stop, E-stop, a fault or shutdown.
    The E-stop is not a state but a latch beside it (``RunnerStatus.estop``): it ends the active
    run (→ idle) and refuses ``start_run`` until cleared.
    """

    IDLE = "idle"
    RUNNING = "running"
    PAUSED = "paused"
    STOPPING = "stopping"
    ERROR = "error"


class Severity(StrEnum):
    INFO = "info"
    WARNING = "warning"
    ERROR = "error"


class ExitStatus(StrEnum):
    """How a run ended: it did what was asked, the operator or the system stopped it, or a
    fault ended it (with a reason beside it)."""

    SUCCESS = "success"
    ABORT = "abort"
    FAIL = "fail"


class EventKind(StrEnum):
    """Every kind of event the event log carries."""

    # run lifecycle
    RUN_STARTED = "run_started"
    RUN_COMPLETE = "run_complete"
    RUN_STOPPED = "run_stopped"
    RUN_PAUSED = "run_paused"
    RUN_RESUMED = "run_resumed"
    RUN_INTERRUPTED = "run_interrupted"
    # safety
    ESTOP = "estop"
    ESTOP_CLEARED = "estop_cleared"
    STALE_FRAME = "stale_frame"
    ROBOT_NOT_FOUND = "robot_not_found"
    ROBOT_LOST = "robot_lost"
    CAMERA_TIMEOUT = "camera_timeout"
    CAMERA_FAULT = "camera_fault"
    CAMERA_RECOVERED = "camera_recovered"
    SERIAL_FAULT = "serial_fault"
    LOOP_EXCEPTION = "loop_exception"
    RECOVERED = "recovered"
    RECORDING_DEGRADED = "recording_degraded"
    RECORDING_RECOVERED = "recording_recovered"
    PUMP_FAULT = "pump_fault"  # the syringe pump refused, raised an alarm or stopped answering
    PUMP_RECOVERED = "pump_recovered"
    PUMP_STOPPED = "pump_stopped"  # on E-stop or shutdown
    # service
    STARTUP = "startup"
    SHUTDOWN = "shutdown"
    CONTROL = "control"
    FIELD_TEST = "field_test"  # a field applied by hand on an idle rig
    FIELD_TEST_ENDED = "field_test_ended"
    SPEED_CALIBRATION = "speed_calibration"  # a speed sweep started, ended, accepted, reset
    LEASE_TAKEOVER = "lease_takeover"
    LEASE_EXPIRED = "lease_expired"
    AUTH_THROTTLED = "auth_throttled"
    RUN_DELETED = "run_deleted"
    RETENTION = "retention"
    OPERATOR_STATE_RESTORED = "operator_state_restored"
    OPERATOR_STATE_REFUSED = "operator_state_refused"  # a bad saved file, put aside
    OPERATOR_STATE_UNSAVED = "operator_state_unsaved"  # a write failed; kept in memory
    OPERATOR_STATE_SAVED = "operator_state_saved"  # writes work again
    PROTOCOL_STARTED = "protocol_started"  # an unattended protocol (backend.experiments)
    PROTOCOL_ENDED = "protocol_ended"
    # perception and navigation (the navigator's own event names, paper Algorithm 2)
    VISION_ERROR = "vision_error"
    HOLD = "hold"
    WAYPOINT_REACHED = "waypoint_reached"
    TARGET_REACHED = "target_reached"
    TARGETS_COMPLETE = "targets_complete"
    ESCAPE_ENTER = "escape_enter"
    ESCAPE_EXIT = "escape_exit"
    OVER_BUDGET = "over_budget"
    NAVIGATION = "navigation"  # a navigator event this version does not name (kind in data)

    @classmethod
    def of_navigator(cls, name: str) -> EventKind:
        """The kind of a navigator event name; one this enum lacks becomes ``NAVIGATION``."""
        try:
            return cls(name)
        except ValueError:
            return cls.NAVIGATION


#: An event's structured data: named JSON values (ids, counts, coordinates [px], reasons).
EventData = dict[str, JsonValue]


@dataclass(frozen=True, slots=True)
class Event:
    """One stored event: id, the run it belongs to (if any), wall time [s since the epoch],
    kind, severity, a one-line message, the client that caused it and optional JSON data."""

    id: int
    run_id: int | None
    t: float
    kind: EventKind
    severity: Severity
    message: str
    client: str | None = None
    data: EventData | None = None

    def to_json(self) -> dict[str, JsonValue]:
        """The event as sent to clients and REST (``op: event`` adds the envelope)."""
        return {
            "id": self.id,
            "run_id": self.run_id,
            "t": self.t,
            "kind": str(self.kind),
            "severity": str(self.severity),
            "message": self.message,
            "client": self.client,
            "data": self.data,
        }


class RecordEvent(Protocol):
    """Store an event and send it to the observer (the runner's ``event``, handed to the
    safety paths and the pump's thread)."""

    def __call__(
        self,
        kind: EventKind,
        severity: Severity,
        message: str,
        client: str | None = None,
        **data: JsonValue,
    ) -> Event: ...
