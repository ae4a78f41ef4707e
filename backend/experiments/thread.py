"""What every protocol's thread shares, whatever its kind (a list of trials,
:mod:`backend.experiments.runner`; a characterisation, :mod:`backend.experiments.sweep_run`):
its progress record under a lock, the operator's requests (pause, skip, abort) that the
thread honours within ``poll_s`` [s], the robot's selection, and how progress is pushed
(at least every second), filed in the store and logged as events."""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import dataclass
from typing import TypeVar

from backend.experiments.progress import (
    ENDED,
    Attempt,
    Outcome,
    ProtocolProgress,
    ProtocolRecord,
    ProtocolState,
)
from backend.experiments.spec import AnyProtocol, NearestRobot, PreviousRobot
from backend.experiments.sweep_result import SweepResult
from backend.experiments.watch import TrialWatch
from backend.loop.runner import Runner
from backend.messages import EventKind, Severity
from backend.recording.store import Store

log = logging.getLogger(__name__)
T = TypeVar("T")
#: Longest the protocol waits for the runner to apply one action, or to end a run [s].
ACTION_TIMEOUT_S = 10.0
#: Progress is pushed at least this often while a repeat runs or rests [s].
PUBLISH_EVERY_S = 1.0


class NotStarted(Exception):
    """A repeat that could not start (the reason is the message)."""


@dataclass
class Requests:
    """The operator's requests, read by the protocol's thread between polls."""

    pause: bool = False
    skip: str | None = None  # who asked
    abort: str | None = None  # why


class ProtocolThread:
    """One protocol on its own thread (:meth:`start`, which runs :meth:`_main`); public
    methods are thread-safe."""

    def __init__(
        self,
        protocol_id: int,
        spec: AnyProtocol,
        runner: Runner,
        store: Store,
        watch: TrialWatch,
        progress: ProtocolProgress,
        publish: Callable[[ProtocolProgress], None] | None = None,
        poll_s: float = 0.02,
    ) -> None:
        self.id, self.spec, self.runner, self.store, self.watch = (
            protocol_id, spec, runner, store, watch,
        )  # fmt: skip
        self._publish = publish or (lambda p: None)
        self.poll_s = poll_s
        self._lock = threading.Lock()
        self._wake = threading.Event()
        self._req = Requests()
        self._progress = progress
        self._result: SweepResult | None = None
        self._last_push = 0.0
        self._thread = threading.Thread(target=self._main, name=f"protocol-{protocol_id}")
        self._thread.daemon = True

    # -- any thread ------------------------------------------------------------------------

    @property
    def progress(self) -> ProtocolProgress:
        with self._lock:
            return self._progress

    @property
    def ended(self) -> bool:
        return self.progress.state in ENDED

    def record(self) -> ProtocolRecord:
        with self._lock:
            result = self._result
        return ProtocolRecord(spec=self.spec, progress=self.progress, result=result)

    def start(self) -> None:
        self._save()
        self._event(EventKind.PROTOCOL_STARTED, f"protocol {self.id} ({self.spec.name}) started")
        self._thread.start()

    def pause(self) -> None:
        self._request(pause=True)

    def resume(self) -> None:
        self._request(pause=False)

    def skip(self, client: str | None) -> None:
        """Skip the repeat under way (or, while resting or paused between repeats, the next)."""
        self._request(skip=client or "unknown")

    def abort(self, why: str) -> None:
        self._request(abort=why)

    def join(self, timeout: float | None = None) -> bool:
        self._thread.join(timeout)
        return not self._thread.is_alive()

    def _request(self, **changes: object) -> None:
        with self._lock:
            for name, value in changes.items():
                setattr(self._req, name, value)
        self._wake.set()

    # -- the protocol's thread ---------------------------------------------------------------

    def _main(self) -> None:
        raise NotImplementedError

    def _eta(self, progress: ProtocolProgress) -> float:
        """The estimated time left [s] at ``progress``."""
        raise NotImplementedError

    def _select(self, rule: NearestRobot | PreviousRobot) -> None:
        """Select the robot by ``rule``: nearest its point, or keep the one tracked (clicked
        again where it was last seen when the tracker has lost it)."""
        st = self.runner.status
        if isinstance(rule, NearestRobot):
            at = rule.at
        elif self.watch.tracking:
            return
        elif st.robot is not None:
            at = st.robot
        else:
            raise NotStarted("no robot is selected (rule: previous)")
        self.watch.clicked()
        self._wait(self.runner.select_robot(*at))
        self._confirm_selection()

    def _confirm_selection(self) -> None:
        """Wait for the frame that selects the robot (:class:`NotStarted` with its error)."""
        deadline = time.monotonic() + ACTION_TIMEOUT_S
        while time.monotonic() < deadline:
            known, error = self.watch.selected()
            if known and error is not None:
                raise NotStarted(f"robot selection: {error}")
            if known:
                return
            time.sleep(self.poll_s)
        raise NotStarted(f"no frame selected the robot within {ACTION_TIMEOUT_S:g} s")

    def _rest(self, rest_s: float) -> tuple[Outcome, str] | None:
        """Wait ``rest_s`` [s] with the runner idle (coils at zero), and while paused; the
        attempt's outcome and reason when it must not start."""
        left = rest_s
        last = time.monotonic()
        while True:
            req = self._requests()
            if req.abort is not None:
                return Outcome.ABORTED, f"protocol {self.id} aborted: {req.abort}"
            if self.runner.status.estop:
                return Outcome.ABORTED, "E-stop"
            if req.skip is not None:
                self._request(skip=None)
                return Outcome.SKIPPED, f"skipped by {req.skip}"
            now = time.monotonic()
            if not req.pause:
                left -= now - last
            last = now
            state = ProtocolState.PAUSED if req.pause else ProtocolState.RESTING
            if left <= 0 and not req.pause:
                return None
            self._set_state(state)
            self._tick()
            self._sleep()

    def _finished(self, state: ProtocolState, reason: str) -> None:
        """File the protocol's end, log it and push it."""
        self._update(state=state, reason=reason, ended_at=time.time(), current=None, eta_s=None)
        self._save()
        severity = Severity.INFO if state is ProtocolState.COMPLETED else Severity.WARNING
        self._event(EventKind.PROTOCOL_ENDED, f"protocol {self.id} {state}: {reason}", severity)
        self._push()

    # -- helpers -------------------------------------------------------------------------

    def _wait(self, fut: Future[T]) -> T:
        return fut.result(ACTION_TIMEOUT_S)

    def _requests(self) -> Requests:
        with self._lock:
            return Requests(self._req.pause, self._req.skip, self._req.abort)

    def _sleep(self) -> None:
        self._wake.wait(self.poll_s)
        self._wake.clear()

    def _file(self, attempt: Attempt) -> tuple[Outcome, str]:
        self._update(attempts=[*self.progress.attempts, attempt])
        self._save()
        self._push()
        return attempt.outcome, attempt.reason

    def _set_state(self, state: ProtocolState) -> None:
        if self.progress.state != state:
            self._update(state=state)
            self._push()

    def _update(self, **changes: object) -> None:
        with self._lock:
            self._progress = self._progress.model_copy(update=changes)
        if "eta_s" not in changes and not self.ended:
            eta = self._eta(self._progress)
            with self._lock:
                self._progress = self._progress.model_copy(update={"eta_s": eta})

    def _tick(self) -> None:
        if time.monotonic() - self._last_push >= PUBLISH_EVERY_S:
            self._push()

    def _push(self) -> None:
        self._last_push = time.monotonic()
        try:
            self._publish(self.progress)
        except Exception:
            log.exception("protocol %d: progress not published", self.id)

    def _save(self) -> None:
        p = self.progress
        self.store.save_protocol(
            self.id, p.name, str(p.state), p.started_at, self.record().model_dump_json()
        )

    def _event(self, kind: EventKind, message: str, severity: Severity = Severity.INFO) -> None:
        self.runner.event(kind, severity, message, self.progress.operator, protocol=self.id)
