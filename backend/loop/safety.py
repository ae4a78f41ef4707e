"""The runner's safety paths: every way the coils go to zero, and the event each one records.

The coils go to zero on a stale frame, a lost robot (the run fails after more than N frames), a
camera timeout or fault, a serial fault, any exception in the loop and shutdown.  The E-stop
latch (``RunnerStatus.estop``) is checked under the coil lock before and after every command, so a
latched E-stop wins over a command already in flight.  A failing zero is logged and flagged in the
status, never raised: these are fault paths.  Everything here runs on the worker thread, except
:meth:`SafetyPaths.zero`, which any thread may call.
"""

from __future__ import annotations

import contextlib
import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

from pydantic import JsonValue

from backend.loop.contract import StepOutput
from backend.loop.status import RunnerStatus
from backend.messages import Event, EventKind, ExitStatus, Severity
from hardware.protocols import Camera, CameraTimeout, CoilDriver, DeviceFault, FieldCommand, Frame

log = logging.getLogger(__name__)
#: Pause after a loop exception [s]: a persistent fault must not spin the CPU.
EXCEPTION_BACKOFF_S = 0.05
#: The same fault repeating: the pause doubles up to this [s], with one event per streak.
MAX_BACKOFF_S = 1.0
REPEAT_WINDOW_S = 30.0
#: Longest the E-stop waits for a coil command in flight before leaving the zero to its sender [s].
ESTOP_LOCK_WAIT_S = 0.05


@dataclass(frozen=True, slots=True)
class Fault:
    """What a loop exception did: its kind and reason, how many identical faults came just
    before it, the pause [s] before the next cycle and when it happened [monotonic s]."""

    kind: EventKind
    reason: str
    repeats: int
    backoff_s: float
    t: float


class Update(Protocol):
    def __call__(self, **changes: Any) -> None:
        """Replace fields of the runner's status snapshot and publish it."""


class RecordEvent(Protocol):
    def __call__(
        self,
        kind: EventKind,
        severity: Severity,
        message: str,
        client: str | None = None,
        **data: JsonValue,
    ) -> Event:
        """Store an event and send it to the observer."""


class EndRun(Protocol):
    def __call__(
        self, status: ExitStatus, reason: str, kind: EventKind, severity: Severity = Severity.INFO
    ) -> None:
        """Zero the coils and close the active run (no-op when none is active)."""


class SafetyPaths:
    """The camera and coil side of the runner, with a zero on every fault."""

    def __init__(
        self,
        camera: Camera,
        coils: CoilDriver,
        status: Callable[[], RunnerStatus],
        update: Update,
        event: RecordEvent,
        end_run: EndRun,
    ) -> None:
        self.camera, self.coils = camera, coils
        self._status, self._update, self._event, self._end_run = status, update, event, end_run
        self._coil_lock = threading.Lock()
        self.lost = 0  # consecutive frames of the active run without the robot
        self._stale_streak = 0
        self._last_fault: Fault | None = None

    def reset_run(self) -> None:
        """A new run starts with no lost frames."""
        self.lost = 0

    # -- camera ----------------------------------------------------------------------------

    def read(self, timeout_s: float) -> Frame | None:
        """The camera's newest frame, or ``None`` after a timeout or fault (coils zeroed)."""
        try:
            frame = self.camera.read(timeout_s)
        except (CameraTimeout, DeviceFault) as exc:
            self._camera_fault(exc)
            return None
        if not self._status().camera_ok:
            self._update(camera_ok=True)
            self._event(EventKind.CAMERA_RECOVERED, Severity.INFO, "camera frames arrive again")
        return frame

    def _camera_fault(self, exc: Exception) -> None:
        kind = (
            EventKind.CAMERA_TIMEOUT if isinstance(exc, CameraTimeout) else EventKind.CAMERA_FAULT
        )
        self.zero()
        was_ok = self._status().camera_ok
        self._update(camera_ok=False)  # the status shows the fault before the run is closed
        if self._status().run_id is not None:
            self._end_run(ExitStatus.FAIL, f"{kind}: {exc}", kind, Severity.ERROR)
        elif was_ok:
            self._event(kind, Severity.ERROR, f"{kind}: {exc}; coils at zero")

    # -- coils -----------------------------------------------------------------------------

    def drive(self, out: StepOutput, stale: bool) -> None:
        """Apply the frame's command, unless stale or the robot is lost (then zero)."""
        if stale:
            self._stale_streak += 1
            if self._stale_streak == 1:
                self._event(
                    EventKind.STALE_FRAME, Severity.WARNING, "stale frame: coils held at zero"
                )
            self.zero()
            return
        self._stale_streak = 0
        if out.robot_lost:
            self.lost += 1
            self.zero()
            if self.lost == 1:
                self._event(
                    EventKind.ROBOT_NOT_FOUND, Severity.WARNING, "robot not found: coils at zero"
                )
            if self.lost > self._status().lost_robot_frames:
                reason = f"robot lost for {self.lost} frames"
                self._end_run(ExitStatus.FAIL, reason, EventKind.ROBOT_LOST, Severity.ERROR)
            return
        self.lost = 0
        self._apply(out.command)

    def _apply(self, command: FieldCommand) -> None:
        """Send ``command`` unless the E-stop is latched; a serial fault fails the run."""
        try:
            with self._coil_lock:
                if self._status().estop:
                    return
                self.coils.apply(command)
                if self._status().estop:  # latched while this command was in flight
                    self.coils.zero()
                    return
        except DeviceFault as exc:
            self._update(coils_ok=False, last_error=f"serial fault: {exc}")
            self._end_run(
                ExitStatus.FAIL, f"serial fault: {exc}", EventKind.SERIAL_FAULT, Severity.ERROR
            )
            return
        active = not command.is_off
        st = self._status()
        if not st.coils_ok or st.coils_active != active:
            self._update(coils_ok=True, coils_active=active)

    def zero(self) -> None:
        """Zero the coils; a failing zero is logged, never raised (we are on a fault path)."""
        try:
            with self._coil_lock:
                self.coils.zero()
        except Exception as exc:
            log.error("coils.zero() failed: %s", exc)
            self._update(coils_ok=False, last_error=f"zero failed: {exc}")
            return
        if self._status().coils_active:
            self._update(coils_active=False)

    def zero_now(self) -> None:
        """The E-stop's zero, from any thread, waiting at most ``ESTOP_LOCK_WAIT_S`` for a
        command in flight.

        The E-stop is latched before this is called, so a thread that still holds the coil lock
        after that wait is inside ``coils.apply``; it checks the latch when the command is out
        and zeroes the coils itself (:meth:`_apply`).  Skipping the zero here then loses
        nothing; otherwise the coils go to zero at once."""
        if not self._coil_lock.acquire(timeout=ESTOP_LOCK_WAIT_S):
            log.warning("E-stop: a coil command is in flight; its sender zeroes the coils")
            return
        try:
            self.coils.zero()
        except Exception as exc:
            log.error("coils.zero() failed on E-stop: %s", exc)
            self._update(coils_ok=False, last_error=f"zero failed: {exc}")
            return
        finally:
            self._coil_lock.release()
        if self._status().coils_active:
            self._update(coils_active=False)

    # -- loop faults -----------------------------------------------------------------------

    def on_exception(self, exc: Exception) -> Fault:
        """Any exception in the loop: zero, fail the active run, and say what happened (the
        runner enters ``error``, then idle).  The same fault again within ``REPEAT_WINDOW_S``
        logs no traceback and records no event, and its pause doubles (up to
        ``MAX_BACKOFF_S``): a persistent fault must neither spin nor flood the log."""
        self.zero()
        reason = f"exception: {type(exc).__name__}: {exc}"
        now = time.monotonic()
        last = self._last_fault
        repeat = last is not None and last.reason == reason and now - last.t < REPEAT_WINDOW_S
        repeats = last.repeats + 1 if repeat and last is not None else 0
        backoff = min(EXCEPTION_BACKOFF_S * 2**repeats, MAX_BACKOFF_S)
        fault = Fault(EventKind.LOOP_EXCEPTION, reason, repeats, backoff, now)
        self._last_fault = fault
        had_run = self._status().run_id is not None
        if repeat and not had_run:
            log.debug("the same loop exception again (%d in a row): %s", repeats + 1, reason)
            return fault
        log.exception("exception in the loop")
        with contextlib.suppress(Exception):
            self._end_run(ExitStatus.FAIL, reason, EventKind.LOOP_EXCEPTION, Severity.ERROR)
        with contextlib.suppress(Exception):
            if not had_run:
                self._event(EventKind.LOOP_EXCEPTION, Severity.ERROR, reason)
        return fault

    def cycle_ok(self) -> Fault | None:
        """A cycle finished without an exception: the fault streak (if any) is over; returns
        the fault it ended, so the runner records one recovery per streak."""
        fault, self._last_fault = self._last_fault, None
        return fault

    def on_shutdown(self) -> None:
        """Shutdown: zero, end the active run ``abort: shutdown``, record the event."""
        self.zero()
        with contextlib.suppress(Exception):
            self._end_run(ExitStatus.ABORT, "shutdown", EventKind.RUN_STOPPED)
        with contextlib.suppress(Exception):
            self._event(EventKind.SHUTDOWN, Severity.WARNING, "runner shut down; coils at zero")
