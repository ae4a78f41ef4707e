"""The runner's safety paths: every way the coils go to zero, and the event each one records.

The coils go to zero on a stale frame, a lost robot (the run fails after more than N frames), a
camera timeout or fault, a serial fault, any exception in the loop and shutdown.  The E-stop
latch (``RunnerStatus.estop``) is checked under the coil lock before and after every command, so a
latched E-stop wins over a command already in flight.  A failing zero is logged and flagged in the
status, never raised: these are fault paths.  Everything here runs on the worker thread, except
:meth:`SafetyPaths.zero` and :meth:`SafetyPaths.zero_now`, which any thread may call.

The :class:`Deadman` holds the operator's manual command: it drives the coils for at most
``MANUAL_TTL_S`` after its last refresh, checked under the coil lock before and after each
command like the E-stop latch, and its own watchdog thread zeroes the coils through
:meth:`SafetyPaths.zero_now` when it expires, whether camera frames arrive or not.
"""

from __future__ import annotations

import contextlib
import logging
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal, Protocol

from backend.loop.contract import StepOutput
from backend.loop.status import ActionRejected, ManualCommand, RunnerStatus
from backend.messages import EventKind, ExitStatus, RecordEvent, Severity
from hardware.protocols import Camera, CameraTimeout, CoilDriver, DeviceFault, FieldCommand, Frame

log = logging.getLogger(__name__)
#: Pause after a loop exception [s]: a persistent fault must not spin the CPU.
EXCEPTION_BACKOFF_S = 0.05
#: The same fault repeating: the pause doubles up to this [s], with one event per streak.
MAX_BACKOFF_S = 1.0
REPEAT_WINDOW_S = 30.0
#: Longest the E-stop waits for a coil command in flight before leaving the zero to its sender [s].
ESTOP_LOCK_WAIT_S = 0.05
#: A manual command drives the coils for this long after its refresh [s] ...
MANUAL_TTL_S = 0.10
#: ... so that the watchdog has them at zero within this bound of the last refresh [s].
DEADMAN_S = 0.15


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
        self._gate_open = False  # the last frame was fresh and saw the robot
        self.sent = FieldCommand.off()  # the field the coils hold now (set under the lock)

    def reset_run(self) -> None:
        """A new run starts with no lost frames (and drives nothing before its first frame)."""
        self.lost = 0
        self._gate_open = False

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

    def drive(self, out: StepOutput, stale: bool, live: Callable[[], bool] | None = None) -> None:
        """Apply the frame's command, unless stale or the robot is lost (then zero); ``live``
        (a manual command's deadman) is checked under the coil lock like the E-stop."""
        self._gate_open = False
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
        self._gate_open = True
        self._apply(out.command, live)

    def drive_now(self, command: FieldCommand, live: Callable[[], bool]) -> None:
        """A fresh manual command, from any thread, without waiting for the next frame: sent
        only while the last frame was fresh and saw the robot, under the coil lock with the
        E-stop and deadman checks of :meth:`_apply`.  A serial fault here zeroes and is left
        to the worker, whose next frame meets it and fails the run."""
        if not self._gate_open:
            return
        try:
            with self._coil_lock:
                if self._status().estop or not live():
                    return
                self.coils.apply(command)
                self.sent = command
                if self._status().estop or not live():
                    self.coils.zero()
                    self.sent = FieldCommand.off()
                    return
        except DeviceFault as exc:
            log.error("manual command failed: %s", exc)
            self.zero()
            return
        if not self._status().coils_active and not command.is_off:
            self._update(coils_active=True)

    def apply_test(self, command: FieldCommand, live: Callable[[], bool]) -> None:
        """A field test's command on an idle rig (no frame gates it: it needs no robot),
        under the coil lock with the E-stop and ``live`` checks of :meth:`_apply`."""
        self._apply(command, live)

    def _apply(self, command: FieldCommand, live: Callable[[], bool] | None = None) -> None:
        """Send ``command`` unless the E-stop is latched (or ``live`` says the command expired:
        then zero); a serial fault fails the run."""
        try:
            with self._coil_lock:
                if self._status().estop:
                    return
                expired = live is not None and not live()
                if not expired:
                    self.coils.apply(command)
                    self.sent = command
                    if self._status().estop:  # latched while this command was in flight
                        self.coils.zero()
                        self.sent = FieldCommand.off()
                        return
                    expired = live is not None and not live()  # expired or stopped meanwhile
                if expired:
                    command = FieldCommand.off()
                    self.coils.zero()
                    self.sent = command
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
                self.sent = FieldCommand.off()
        except Exception as exc:
            log.error("coils.zero() failed: %s", exc)
            self._update(coils_ok=False, last_error=f"zero failed: {exc}")
            return
        if self._status().coils_active:
            self._update(coils_active=False)

    def zero_now(self, why: str = "E-stop") -> None:
        """The E-stop's (and the deadman's) zero, from any thread, waiting at most
        ``ESTOP_LOCK_WAIT_S`` for a command in flight.

        The E-stop is latched (the manual command cleared) before this is called, so a thread
        that still holds the coil lock after that wait is inside ``coils.apply``; it checks the
        latch (the deadman) when the command is out and zeroes the coils itself
        (:meth:`_apply`).  Skipping the zero here then loses nothing; otherwise the coils go to
        zero at once."""
        if not self._coil_lock.acquire(timeout=ESTOP_LOCK_WAIT_S):
            log.warning("%s: a coil command is in flight; its sender zeroes the coils", why)
            return
        try:
            self.coils.zero()
            self.sent = FieldCommand.off()
        except Exception as exc:
            log.error("coils.zero() failed on %s: %s", why, exc)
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


ZeroReason = Literal["manual stop", "deadman"]


@dataclass(frozen=True, slots=True)
class ManualZero:
    """The coils' last zero by the manual drive: why (``manual stop`` or ``deadman``), when
    [epoch s], and how long after the last refresh the deadman saw [s]."""

    reason: ZeroReason
    t: float
    after_refresh_s: float


class Deadman:
    """The operator's latest manual command, valid for ``ttl_s`` after each refresh.

    :meth:`refresh` stores a command (only while a manual run is engaged), :meth:`stop` clears
    it and zeroes at once; :meth:`live` is what the coil path checks under its lock.  The
    watchdog thread (started with the first command) sleeps until the current command's
    expiry and then clears it and calls ``zero`` (:meth:`SafetyPaths.zero_now`) from its own
    thread, so an expired command is zeroed within ``DEADMAN_S`` of its refresh whatever the
    camera does.  ``zeroes`` records each watchdog zero as (refresh, zeroed) [monotonic s].
    """

    def __init__(
        self,
        zero: Callable[[str], None],
        ttl_s: float = MANUAL_TTL_S,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self._zero, self.ttl_s, self._clock = zero, ttl_s, clock
        self._cond = threading.Condition()
        self._run_id: int | None = None
        self._command: ManualCommand | None = None
        self._closed = False
        self._thread: threading.Thread | None = None
        self.zeroes: deque[tuple[float, float]] = deque(maxlen=1000)
        self.last_zero: ManualZero | None = None
        self._last_refresh: float | None = None  # [monotonic s]
        self._seqs: dict[str | None, int] = {}  # the newest command seq per client
        self.zeroed = threading.Event()  # set at each watchdog zero (tests wait on it)

    @property
    def run_id(self) -> int | None:
        """The manual run being driven, or None (no manual run is active)."""
        return self._run_id

    def engage(self, run_id: int) -> None:
        with self._cond:
            self._run_id, self._command = run_id, None

    def disengage(self) -> None:
        with self._cond:
            self._run_id, self._command = None, None
            self._cond.notify_all()

    def refresh(
        self,
        heading: float,
        speed: float,
        client: str | None,
        seq: int | None = None,
        assist: bool = False,
    ) -> ManualCommand | None:
        """Store the operator's command (valid for ``ttl_s``); a zero speed is :meth:`stop`.
        A ``seq`` not above the client's newest is a late arrival (a refresh overtaken by the
        stop sent after it): ignored, returns None."""
        if not self._newest(client, seq):
            return None
        if speed <= 0.0:
            self.stop()
            now = self._clock()
            return ManualCommand(heading, 0.0, client, now, now)
        with self._cond:
            if self._run_id is None:
                raise ActionRejected("no manual run is active: start one (kind manual)")
            now = self._clock()
            cmd = ManualCommand(heading, speed, client, now, now + self.ttl_s, assist)
            self._command, self._last_refresh = cmd, now
            self._ensure_watchdog()
            self._cond.notify_all()
        return cmd

    def _newest(self, client: str | None, seq: int | None) -> bool:
        if seq is None:
            return True
        with self._cond:
            if seq <= self._seqs.get(client, -1):
                return False
            if len(self._seqs) > 64:
                self._seqs.clear()
            self._seqs[client] = seq
            return True

    def stop(self) -> None:
        """The operator let go: clear the command and zero the coils now."""
        with self._cond:
            had = self._command is not None
            self._command = None
            self._cond.notify_all()
        if had:
            self._zero("manual stop")
            self._record("manual stop")

    def current(self) -> ManualCommand | None:
        """The command that may drive the coils now (None: none, or it expired)."""
        cmd = self._command
        return cmd if cmd is not None and self._clock() < cmd.expires else None

    def live(self) -> bool:
        return self.current() is not None

    def close(self) -> None:
        with self._cond:
            self._closed, self._run_id, self._command = True, None, None
            self._cond.notify_all()
            thread = self._thread
        if thread is not None:
            thread.join(5.0)

    def _ensure_watchdog(self) -> None:
        if self._thread is None and not self._closed:
            self._thread = threading.Thread(target=self._watch, name="deadman", daemon=True)
            self._thread.start()

    def _watch(self) -> None:
        while True:
            with self._cond:
                while not self._closed and self._command is None:
                    self._cond.wait()
                if self._closed:
                    return
                cmd = self._command
                assert cmd is not None
                left = cmd.expires - self._clock()
                if left > 0:
                    self._cond.wait(left)
                    continue  # refreshed, stopped or closed meanwhile: look again
                self._command = None
            self._zero("deadman")
            self.zeroes.append((cmd.t, self._clock()))
            self._record("deadman")
            self.zeroed.set()

    def _record(self, reason: ZeroReason) -> None:
        last = self._last_refresh
        after = 0.0 if last is None else self._clock() - last
        self.last_zero = ManualZero(reason, time.time(), after)
