"""The worker runner: camera → pipeline → coils at camera rate on one thread.

Operator actions are queued and applied *between cycles* on the worker thread (so the pipeline
is never touched concurrently; :mod:`backend.loop.actions`); pause and stop are requests
honoured there too.  The camera returns its newest frame (latest wins) and a frame older than
``stale_frame_s`` never drives the coils.  The coils go to zero on stop, pause, E-stop (latched
until cleared), any exception in the loop (then the runner recovers to idle), a robot lost for
more than N frames, a camera timeout or fault, a serial fault and shutdown, and every one of
these is an event (:mod:`backend.loop.safety`).

A run is ``auto`` (the navigator drives) or ``manual``: then the pipeline still perceives and
tracks (``active=False``) and each frame drives the operator's latest unexpired command
(:meth:`Runner.manual_drive`) through the same coil path, E-stop latch and faults; the
:class:`~backend.loop.safety.Deadman` zeroes the coils when the command is not refreshed.

The state changes only through :meth:`Runner._set_state`, against the transition table and
diagram of :class:`backend.loop.status.RunState`.  :meth:`Runner.step_once` runs one cycle on
the caller's thread, so tests (and tools) can drive the runner without a live worker thread.

The loop never waits on I/O: telemetry and events go to the store's writer thread through
bounded in-memory queues (:mod:`backend.recording.writer`), and the run's frames go to the
observer.  When recording fails the run goes on (the rule is written in
:mod:`backend.recording.writer`): ``RunnerStatus.recording_ok`` turns False with the reason,
and one event marks each change.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import asdict, replace
from typing import Any, TypeVar

from pydantic import JsonValue

from backend.loop.actions import ActionQueue
from backend.loop.contract import (
    FramePipeline,
    LoopParams,
    SpeedModel,
    StepOutput,
    TunableSegmentation,
)
from backend.loop.field_test import FieldTestInfo, FieldTimer, clamped, describe
from backend.loop.safety import Deadman, Fault, SafetyPaths
from backend.loop.status import (
    ACTIVE,
    ActionRejected,
    ManualCommand,
    NullObserver,
    Point,
    RunKind,
    RunnerConfig,
    RunnerObserver,
    RunnerStatus,
    check_transition,
)
from backend.loop.telemetry_message import FpsMeter, params_dict, telemetry_message
from backend.messages import Event, EventKind, ExitStatus, RunState, Severity
from backend.recording.store import ProtocolTag, RunStart, Store
from backend.telemetry import CoilTelemetry, TelemetryMessage
from backend.vision.tuning import SegmentationSettings
from hardware.protocols import Camera, CoilDriver, FieldCommand, Frame

log = logging.getLogger(__name__)
__all__ = ["ActionRejected", "Runner", "RunnerConfig", "RunnerStatus", "RunState"]
T = TypeVar("T")


class Runner:
    """Owns the worker thread; public methods are thread-safe and return quickly."""

    def __init__(
        self,
        camera: Camera,
        coils: CoilDriver,
        pipeline: FramePipeline,
        store: Store,
        config: RunnerConfig | None = None,
        observer: RunnerObserver | None = None,
    ) -> None:
        self.camera, self.coils, self.pipeline, self.store = camera, coils, pipeline, store
        self.config = config or RunnerConfig()
        self.observer: RunnerObserver = observer or NullObserver()
        self._lock = threading.RLock()  # guards _status replacement and the E-stop latch
        self._status = RunnerStatus(
            params=self.config.params,
            lost_robot_frames=self.config.lost_robot_frames,
            um_per_px=self.config.um_per_px,
            objective=self.config.objective,
            speed_model=self.config.speed_model,
        )
        self._shutdown = threading.Event()
        self._actions = ActionQueue(self._shutdown)
        self._safety = SafetyPaths(
            camera, coils, lambda: self._status, self._update, self.event, self._end_run
        )
        self._deadman = Deadman(self._safety.zero_now)
        self._field = FieldTimer(self._field_expired)
        self._fps = FpsMeter()
        self.cycle_ms: deque[float] = deque(maxlen=100_000)  # frame in → command out + publish
        self._thread = threading.Thread(target=self._main, name="runner", daemon=True)
        self._finished = False
        self._estop_hooks: list[Callable[[], None]] = []

    # -- lifecycle ------------------------------------------------------------------------

    def start(self) -> None:
        self._thread.start()

    def close(self, timeout: float = 10.0) -> None:
        """Stop the worker: the active run ends ``abort: shutdown`` and the coils go to zero."""
        self._shutdown.set()
        if self._thread.is_alive():
            self._thread.join(timeout)
        elif not self._finished:  # never started (driven by step_once): finish here
            self._finish()
        self._deadman.close()
        self._field.stop()
        self._safety.zero()  # again, from this thread, in case the worker was stuck

    def step_once(self) -> None:
        """Run one cycle on the calling thread: pending actions, one camera read, one frame.

        For tests and tools that drive the runner without its worker thread (never call it
        while the thread runs).  A loop exception is handled as on the worker, without the
        pause that follows it there."""
        if self._thread.is_alive():
            raise RuntimeError("step_once() drives a runner whose worker thread is not started")
        self._guarded_cycle()

    @property
    def status(self) -> RunnerStatus:
        return self._status

    @property
    def alive(self) -> bool:
        return self._thread.is_alive()

    @property
    def deadman(self) -> Deadman:
        """The manual command and its watchdog (the manual run it drives, if any)."""
        return self._deadman

    @property
    def field_test(self) -> FieldTestInfo | None:
        """The field test holding the coils, if any."""
        return self._field.current

    @property
    def field_timer(self) -> FieldTimer:
        return self._field

    def start_field_test(
        self, command: FieldCommand, seconds: float, client: str | None = None, log: bool = True
    ) -> Future[FieldTestInfo]:
        """Hold ``command`` (clamped to the rig's limits) on an idle rig for ``seconds`` [s],
        then zero (:mod:`backend.loop.field_test`); refused while the E-stop is latched or a
        run is active.  A run that starts ends the test first.  ``log`` False: no event (a
        speed calibration's steps; it logs its own)."""
        return self.submit(lambda: self._start_field_test(command, seconds, client, log))

    def stop_field_test(self, client: str | None = None, log: bool = True) -> FieldTestInfo | None:
        """End the field test now, from any thread (the coils go to zero at once)."""
        info = self._field.stop()
        if info is not None:
            self._safety.zero_now("field test stopped")
            if log:
                self.event(EventKind.FIELD_TEST_ENDED, Severity.INFO, "field test stopped", client)
        return info

    def _start_field_test(
        self, command: FieldCommand, seconds: float, client: str | None, log: bool = True
    ) -> FieldTestInfo:
        st = self._status
        if st.estop:
            raise ActionRejected("E-stop is latched: clear it first")
        if st.state != RunState.IDLE:
            raise ActionRejected(f"a field test needs an idle rig, not {st.state}")
        command = clamped(command)
        info = self._field.start(command, seconds, client)
        self._safety.apply_test(command, self._field.live)
        what = (f"field test: {describe(command)} for {seconds:g} s"
                f"{'' if self._field.live() else ' (refused: coils at zero)'}")  # fmt: skip
        if log:
            self.event(EventKind.FIELD_TEST, Severity.WARNING, what, client)
        return info

    def _field_expired(self, why: str) -> None:
        self._safety.zero_now(why)
        self.event(EventKind.FIELD_TEST_ENDED, Severity.INFO, f"{why}: coils at zero")

    @property
    def run_kind(self) -> RunKind | None:
        """The active run's kind, or None when no run is active."""
        if self._status.run_id is None:
            return None
        return RunKind.MANUAL if self._deadman.run_id is not None else RunKind.AUTO

    # -- operator actions (any thread) ----------------------------------------------------

    def submit(self, action: Callable[[], T]) -> Future[T]:
        """Queue ``action`` to run on the worker thread between cycles."""
        return self._actions.submit(action)

    def select_robot(self, x: float, y: float) -> Future[Point]:
        def act() -> Point:
            robot = self.pipeline.select_robot(x, y)
            self._update(robot=robot)
            return robot

        return self.submit(act)

    def set_targets(self, targets: list[Point]) -> Future[None]:
        return self.submit(lambda: self._apply_points("targets", targets))

    def edit_points(
        self, name: str, edit: Callable[[list[Point]], list[Point]]
    ) -> Future[list[Point]]:
        """Apply ``edit`` to the current ``targets`` or ``waypoints`` list atomically."""

        def act() -> list[Point]:
            current: tuple[Point, ...] = getattr(self._status, name)
            new = edit(list(current))
            self._apply_points(name, new)
            return new

        return self.submit(act)

    def set_inflation(self, obstacle_id: int, delta: float) -> Future[None]:
        def act() -> None:
            self.pipeline.set_inflation(obstacle_id, delta)
            table = dict(self._status.inflation) | {obstacle_id: delta}
            self._update(inflation=tuple(sorted(table.items())))

        return self.submit(act)

    def set_params(self, params: LoopParams, lost_robot_frames: int | None = None) -> Future[None]:
        def act() -> None:
            self.pipeline.set_params(params)
            lost = lost_robot_frames or self._status.lost_robot_frames
            self._update(params=params, lost_robot_frames=lost)

        return self.submit(act)

    def set_scale(self, um_per_px: float, objective: str | None = None) -> Future[None]:
        """The image scale [µm/px] from the next frame on: the telemetry's µm/s, and the record
        of every run started after it (with ``objective``, the preset that gave it)."""

        def act() -> None:
            self.pipeline.set_scale(um_per_px)
            self._update(um_per_px=um_per_px, objective=objective)

        return self.submit(act)

    def set_speed_model(self, model: SpeedModel | None) -> Future[None]:
        """The fitted speed model (paper Fig. 8D) the navigator's v_m follows from the next
        frame on, logged in every run started after it (None: the rig's own)."""

        def act() -> None:
            self.pipeline.set_speed_model(model)
            self._update(speed_model=model)

        return self.submit(act)

    @property
    def tunable(self) -> TunableSegmentation | None:
        """The pipeline, when its segmentation can be tuned live (else None)."""
        return self.pipeline if isinstance(self.pipeline, TunableSegmentation) else None

    def set_segmentation(self, change: dict[str, Any]) -> Future[SegmentationSettings]:
        """Merge ``change`` (validated fields of :class:`SegmentationSettings`) into the
        pipeline's segmentation between cycles, so one frame is segmented with one setting;
        :class:`ActionRejected` when the pipeline has none to tune."""

        def act() -> SegmentationSettings:
            tunable = self.tunable
            if tunable is None:
                raise ActionRejected("this pipeline has no segmentation to tune")
            now = tunable.segmentation().model_dump()
            settings = SegmentationSettings.model_validate(now | change)
            tunable.set_segmentation(settings)
            return settings

        return self.submit(act)

    def start_run(
        self,
        operator: str | None = None,
        note: str | None = None,
        kind: RunKind = RunKind.AUTO,
        protocol: ProtocolTag | None = None,
    ) -> Future[int]:
        """Start a run (its id); ``protocol`` tags the run with the protocol trial it is."""
        return self.submit(lambda: self._begin_run(operator, note, kind, protocol))

    def manual_drive(
        self,
        heading: float,
        speed: float,
        client: str | None = None,
        seq: int | None = None,
        assist: bool = False,
    ) -> ManualCommand | None:
        """Refresh the operator's command (any thread, at once): roll toward ``heading`` [rad]
        at ``speed`` × f (0..1; 0 zeroes the coils now) for ``Deadman.ttl_s``, on every frame
        and at once when the last frame was fresh and saw the robot
        (:meth:`SafetyPaths.drive_now`).  With ``assist`` each frame's heading goes through
        the collision veto on that frame's perception first (and so it drives from the next
        frame on, not at once).  A drive (``speed`` > 0) is refused
        (:class:`ActionRejected`) while the E-stop is latched or no manual run is running; a
        stop never is (the coils are at zero after it, whatever the state: a page letting go
        just as the run ends must not see an error).  A late ``seq`` is ignored (None)."""
        st = self._status
        if speed <= 0.0:
            return self._deadman.refresh(heading, 0.0, client, seq)
        if st.estop:
            raise ActionRejected("E-stop is latched: clear it first")
        if self._deadman.run_id is None:
            raise ActionRejected("no manual run is active: start one (kind manual)")
        if st.state != RunState.RUNNING:
            raise ActionRejected(f"cannot drive while {st.state}")
        cmd = self._deadman.refresh(heading, speed, client, seq, assist)
        if cmd is not None and not assist:  # at once (gated by the last frame's checks)
            self._safety.drive_now(cmd.field(st.params), self._manual_live)
        return cmd

    def _manual_live(self) -> bool:
        """A manual command may drive the coils: unexpired, and the run is running (checked
        under the coil lock; pause and stop change the state before they zero)."""
        return self._deadman.live() and self._status.state == RunState.RUNNING

    def stop_run(
        self, reason: str = "operator stop", status: ExitStatus = ExitStatus.ABORT
    ) -> Future[None]:
        """End the active run with ``status`` (``fail`` for a protocol's time limit) and
        ``reason``; the coils go to zero."""
        with self._lock:
            if self._status.state in (RunState.RUNNING, RunState.PAUSED):
                self._set_state(RunState.STOPPING)
        return self.submit(lambda: self._end_run(status, reason, EventKind.RUN_STOPPED))

    def pause(self) -> Future[None]:
        return self.submit(lambda: self._pause(True))

    def resume(self) -> Future[None]:
        return self.submit(lambda: self._pause(False))

    def estop(self, client: str | None = None) -> None:
        """Latch the E-stop and zero the coils now, from the caller's thread, before anything
        that can block: the latch is a status swap, the zero never waits on a command in flight
        (:meth:`SafetyPaths.zero_now`).  Only then is it published and logged; a failing log
        (full disk, locked database) is reported and never undoes the stop."""
        with self._lock:
            self._status = replace(self._status, estop=True)
        self._field.stop()  # a few assignments under its own lock
        self._safety.zero_now()
        for hook in self._estop_hooks:  # each returns at once (the pump's: a queue put)
            try:
                hook()
            except Exception:
                log.exception("an E-stop hook failed (the coils are at zero)")
        self.submit(lambda: self._end_run(ExitStatus.ABORT, "E-stop", EventKind.RUN_STOPPED))
        self.observer.on_state(self._status)
        who = client or "unknown"
        try:
            self.event(EventKind.ESTOP, Severity.ERROR, f"E-stop pressed by {who}", client)
        except Exception as exc:
            log.error("E-stop by %s latched, but its event could not be stored: %s", who, exc)

    def add_estop_hook(self, hook: Callable[[], None]) -> None:
        """Call ``hook`` on every E-stop, on the caller's thread, right after the coils' zero:
        it must return at once (stop other devices by queueing, never by waiting on them)."""
        self._estop_hooks.append(hook)

    def clear_estop(self, client: str | None = None) -> None:
        with self._lock:
            self._update(estop=False)
        self.event(
            EventKind.ESTOP_CLEARED,
            Severity.WARNING,
            f"E-stop cleared by {client or 'unknown'}",
            client,
        )

    def event(
        self,
        kind: EventKind,
        severity: Severity,
        message: str,
        client: str | None = None,
        **data: JsonValue,
    ) -> Event:
        """Store an event (tagged with the active run) and send it to the observer; the store
        only queues it, so this never waits on the disk."""
        return self._event_for(self._status.run_id, kind, severity, message, client, **data)

    def _event_for(
        self,
        run_id: int | None,
        kind: EventKind,
        severity: Severity,
        message: str,
        client: str | None = None,
        **data: JsonValue,
    ) -> Event:
        ev = self.store.add_event(run_id, kind, severity, message, client, data or None)
        self.observer.on_event(ev)
        log.log(
            logging.ERROR if severity is Severity.ERROR else logging.INFO, "%s: %s", kind, message
        )
        return ev

    # -- worker-side actions --------------------------------------------------------------

    def _apply_points(self, name: str, points: list[Point]) -> None:
        pts = [(float(x), float(y)) for x, y in points]
        if name == "targets":
            self.pipeline.set_targets(pts)
        else:
            self.pipeline.set_waypoints(pts)
        self._update(**{name: tuple(pts)})

    def _begin_run(
        self,
        operator: str | None,
        note: str | None = None,
        kind: RunKind = RunKind.AUTO,
        protocol: ProtocolTag | None = None,
    ) -> int:
        st = self._status
        if st.estop:
            raise ActionRejected("E-stop is latched: clear it first")
        if st.state in ACTIVE:
            raise ActionRejected(f"run {st.run_id} is already active")
        if st.robot is None:
            raise ActionRejected("select the robot first")
        if kind is RunKind.AUTO and not st.targets:
            raise ActionRejected("add at least one target first")
        refusal = self.store.refuse_recording()  # a cached check: no I/O here
        if refusal is not None:
            raise ActionRejected(f"cannot record a run: {refusal}")
        if self._field.stop() is not None:  # a run takes the coils from a field test
            self._safety.zero()
        self.pipeline.reset_run()
        tunable = self.tunable
        segmentation = {} if tunable is None else {
            "segmentation": tunable.segmentation().model_dump(mode="json")
        }  # fmt: skip
        run_id = self.store.create_run(
            RunStart(
                params=params_dict(st.params)
                | {
                    "lost_robot_frames": st.lost_robot_frames,
                    "um_per_px": st.um_per_px,
                    "objective": st.objective,
                    "speed_model": None if st.speed_model is None else asdict(st.speed_model),
                }
                | segmentation,
                rig=self.config.rig,
                software_version=self.config.software_version,
                targets=list(st.targets),
                waypoints=list(st.waypoints),
                operator=operator,
                note=note,
                kind=str(kind),
                protocol=protocol,
            )
        )
        self._safety.reset_run()
        if kind is RunKind.MANUAL:
            self._deadman.engage(run_id)
        self._notify_run(run_id)
        self._set_state(RunState.RUNNING, run_id=run_id, last_error=None)
        what = f"{'manual ' if kind is RunKind.MANUAL else ''}run {run_id} started"
        self.event(EventKind.RUN_STARTED, Severity.INFO, what, operator, run_kind=str(kind))
        return run_id

    def _notify_run(self, run_id: int | None) -> None:
        """Tell the observer a run started or ended; its failure degrades the recording and
        never the run (the coils do not depend on it)."""
        try:
            self.observer.on_run(run_id)
        except Exception as exc:
            log.exception("the observer failed to %s recording", "start" if run_id else "stop")
            self.store.report_sink("observer", run_id, f"{type(exc).__name__}: {exc}")

    def _end_run(
        self, status: ExitStatus, reason: str, kind: EventKind, severity: Severity = Severity.INFO
    ) -> None:
        """Zero the coils and close the active run (no-op when none is active).  The status
        leaves the run first, so nothing after this point is filed under it."""
        self._deadman.disengage()
        self._safety.zero()
        run_id = self._status.run_id
        if run_id is None:
            if self._status.state in ACTIVE:
                self._set_state(RunState.IDLE)
            return
        self._set_state(RunState.IDLE, run_id=None)
        self.store.end_run(run_id, status, reason)
        self._notify_run(None)
        self._event_for(
            run_id, kind, severity, f"run {run_id} ended: {status}: {reason}", run=run_id
        )

    def _pause(self, pause: bool) -> None:
        state = self._status.state
        if pause and state == RunState.RUNNING:
            self._set_state(RunState.PAUSED)  # first: a manual command sees it under the lock
            self._safety.zero()
            self.event(EventKind.RUN_PAUSED, Severity.INFO, "run paused; coils at zero")
        elif not pause and state == RunState.PAUSED:
            self._set_state(RunState.RUNNING)
            self.event(EventKind.RUN_RESUMED, Severity.INFO, "run resumed")
        else:
            raise ActionRejected(f"cannot {'pause' if pause else 'resume'} while {state}")

    # -- the loop -------------------------------------------------------------------------

    def _main(self) -> None:
        try:
            self.pipeline.set_params(self._status.params)
            if self._status.um_per_px is not None:
                self.pipeline.set_scale(self._status.um_per_px)
            if self._status.speed_model is not None:
                self.pipeline.set_speed_model(self._status.speed_model)
        except Exception as exc:
            self._fault(exc)
        while not self._shutdown.is_set():
            pause = self._guarded_cycle()
            if pause > 0:
                self._shutdown.wait(pause)
        self._finish()

    def _finish(self) -> None:
        self._finished = True
        self._safety.on_shutdown()
        self._actions.reject_pending()

    def _guarded_cycle(self) -> float:
        """One cycle; any fault in it zeroes, is recorded and enters ``error``.  Returns the
        pause [s] before the next cycle (0 after a good one)."""
        try:
            self._cycle()
        except Exception as exc:  # any fault in the loop: zero, record, recover to idle
            return self._fault(exc).backoff_s
        streak = self._safety.cycle_ok()
        if streak is not None:
            n = streak.repeats + 1
            self.event(EventKind.RECOVERED, Severity.INFO, f"runner recovered to idle ({n} faults)")
        return 0.0

    def _fault(self, exc: Exception) -> Fault:
        fault = self._safety.on_exception(exc)
        self._set_state(RunState.ERROR, last_error=fault.reason)
        return fault

    def _cycle(self) -> None:
        if self._status.state == RunState.ERROR:
            self._set_state(RunState.IDLE)
        self._actions.run_pending()
        self._watch_recording()
        frame = self._safety.read(self.config.camera_timeout_s)
        if frame is not None:
            self._step(frame)

    def _watch_recording(self) -> None:
        """Mirror the store's health in the status, with one event per change."""
        health, st = self.store.health, self._status
        if health.ok == st.recording_ok:
            return
        self._update(recording_ok=health.ok, recording_error=health.reason)
        if health.ok:
            self.event(
                EventKind.RECORDING_RECOVERED,
                Severity.INFO,
                "recording works again",
                recording="ok",
            )
        else:
            what = f"recording degraded: {health.reason}; the run goes on"
            self.event(EventKind.RECORDING_DEGRADED, Severity.ERROR, what, recording="degraded")

    def _step(self, frame: Frame) -> None:
        t0 = time.perf_counter()
        state, manual = self._status.state, self._deadman.run_id is not None
        stale = self._age(frame) > self.config.stale_frame_s
        out = self.pipeline.process(frame, active=state == RunState.RUNNING and not manual)
        t1 = time.perf_counter()
        if state == RunState.RUNNING and manual:
            self._manual_command(out)
            self._safety.drive(out, stale, self._manual_live)
        elif state == RunState.RUNNING:
            self._safety.drive(out, stale)
        t2 = time.perf_counter()
        message = self._telemetry(frame, out, stale, {"pipeline": t1 - t0, "coils": t2 - t1})
        st = self._status
        if st.run_id is not None and st.state in ACTIVE:  # idle frames are never filed
            self.store.add_telemetry(st.run_id, message)
        self.observer.on_frame(out.annotated, frame, message)
        for ev in out.events:
            self.event(ev.kind, ev.severity, ev.message)
        if out.finished and self._status.state == RunState.RUNNING:
            self._end_run(ExitStatus.SUCCESS, "all targets reached", EventKind.RUN_COMPLETE)
        self.cycle_ms.append((time.perf_counter() - t0) * 1e3)

    def _manual_command(self, out: StepOutput) -> None:
        """The frame's command is the operator's latest unexpired one (off when none),
        through the collision veto when assisted (a hold is off), clamped to the rig's limits;
        the telemetry carries it, and ``vetoed`` when the veto changed it."""
        cmd = self._deadman.current()
        vetoed = False
        if cmd is not None and cmd.assist and not out.robot_lost:
            heading, vetoed = self.pipeline.assist(cmd.heading, cmd.speed)
            cmd = None if heading is None else replace(cmd, heading=heading)
        command = FieldCommand.off() if cmd is None else cmd.field(self._status.params)
        out.command = command
        sent = "off" if command.is_off else CoilTelemetry(
            alpha=round(command.alpha, 5), beta=round(command.beta, 5),
            frequency=command.frequency, amplitude=command.amplitude,
        )  # fmt: skip
        out.telemetry = out.telemetry.model_copy(update={"command": sent, "vetoed": vetoed})

    def _telemetry(
        self, frame: Frame, out: StepOutput, stale: bool, seconds: dict[str, float]
    ) -> TelemetryMessage:
        fps = self._fps.tick(time.monotonic())
        height, width = frame.image.shape[:2]
        robot = out.telemetry.robot_xy
        extra = {"robot": robot} if robot is not None else {}
        self._update(seq=frame.seq, fps=fps, frame_size=(width, height), **extra)
        st, model = self._status, self.config.coil_currents
        return telemetry_message(
            frame, out, age_s=self._age(frame), run_id=st.run_id, state=st.state,
            stale=stale, lost_frames=self._safety.lost, fps=fps, seconds=seconds,
            currents=None if model is None else model(self._safety.sent),
        )  # fmt: skip

    def _age(self, frame: Frame) -> float:
        """Frame age [s] (0 when the camera's clock is simulated)."""
        if not self.config.monotonic_clock:
            return 0.0
        return time.monotonic() - frame.t_capture

    def _set_state(self, state: RunState, **changes: Any) -> None:
        """The one place the state changes; :data:`~backend.loop.status.TRANSITIONS` says
        which changes are allowed (anything else is a bug: :class:`IllegalTransition`)."""
        with self._lock:
            check_transition(self._status.state, state)
            self._status = replace(self._status, state=state, **changes)
            status = self._status
        self.observer.on_state(status)

    def _update(self, **changes: Any) -> None:
        """Replace fields of the status other than ``state`` and publish it."""
        if "state" in changes:
            raise TypeError("the state changes only through _set_state")
        with self._lock:
            self._status = replace(self._status, **changes)
            status = self._status
        self.observer.on_state(status)
