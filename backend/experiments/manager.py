"""The protocols of one rig: at most one runs at a time, of any kind (a list of trials,
:class:`~backend.experiments.runner.ProtocolRun`; a characterisation,
:class:`~backend.experiments.sweep_run.SweepRun`); the others are filed in the store (their
spec, progress and result) and read back from it, so a protocol's report outlives a restart."""

from __future__ import annotations

import threading
from collections.abc import Callable

from backend.experiments.flow import FlowSetter, PumpFlow
from backend.experiments.progress import ProtocolProgress, ProtocolRecord
from backend.experiments.runner import ProtocolRun
from backend.experiments.spec import AnyProtocol, FlowProtocol, ProtocolSpec
from backend.experiments.sweep_run import SweepContext, SweepRun
from backend.experiments.thread import ProtocolThread
from backend.experiments.watch import TrialWatch
from backend.loop.runner import Runner
from backend.recording.store import Store


class ProtocolRefused(Exception):
    """A protocol the rig cannot take now (HTTP 409): one is running, a run is active, a field
    test holds the coils, the E-stop is latched."""


class ProtocolInvalid(ValueError):
    """A protocol this rig cannot run at all (HTTP 422): every problem, named by its field."""

    def __init__(self, problems: list[str]) -> None:
        super().__init__("; ".join(problems))
        self.problems = problems


class UnknownProtocol(KeyError):
    """No protocol with that id (HTTP 404)."""


class ProtocolEnded(Exception):
    """A request for a protocol that has ended (HTTP 409)."""


class ProtocolManager:
    """Starts protocols on ``runner`` and answers for them; thread-safe.  ``sweeps`` is what
    a characterisation needs of the rig (None: the rig runs none); ``busy`` says why the rig
    cannot take a protocol now (a speed calibration sweeping), or None."""

    def __init__(
        self,
        runner: Runner,
        store: Store,
        watch: TrialWatch,
        frame_size: Callable[[], tuple[int, int]],
        flow: FlowSetter | None = None,
        publish: Callable[[ProtocolProgress], None] | None = None,
        poll_s: float = 0.02,
        sweeps: SweepContext | None = None,
        busy: Callable[[], str | None] = lambda: None,
    ) -> None:
        self.runner, self.store, self.watch = runner, store, watch
        self.frame_size, self.flow, self.publish, self.poll_s = frame_size, flow, publish, poll_s
        self.sweeps, self.busy = sweeps, busy
        self._lock = threading.Lock()
        self._active: ProtocolThread | None = None

    @property
    def active(self) -> ProtocolThread | None:
        """The protocol running now (None: none)."""
        run = self._active
        return None if run is None or run.ended else run

    def owns_run(self, run_id: int | None) -> bool:
        """Whether the run ``run_id`` is one of the running protocol's."""
        active = self.active
        current = None if active is None else active.progress.current
        return run_id is not None and current is not None and current.run_id == run_id

    def start(self, spec: AnyProtocol, operator: str | None) -> ProtocolProgress:
        """Check ``spec`` against the rig and start it (:class:`ProtocolInvalid`,
        :class:`ProtocolRefused`)."""
        problems = self._problems(spec)
        if problems:
            raise ProtocolInvalid(problems)
        with self._lock:
            if self.active is not None:
                raise ProtocolRefused(f"protocol {self.active.id} is running: abort it first")
            st = self.runner.status
            if st.estop:
                raise ProtocolRefused("E-stop is latched: clear it first")
            if st.run_id is not None:
                raise ProtocolRefused(f"run {st.run_id} is active: stop it first")
            if (why := self.busy()) is not None:
                raise ProtocolRefused(why)
            if self.runner.field_test is not None:
                raise ProtocolRefused("a field test holds the coils: zero it first")
            run: ProtocolThread
            pid = self.store.new_protocol_id()
            if isinstance(spec, ProtocolSpec):
                run = ProtocolRun(pid, spec, self.runner, self.store, self.watch, operator,
                                  self.flow, self.publish, self.poll_s)  # fmt: skip
            else:
                assert self.sweeps is not None  # checked with the problems
                run = SweepRun(pid, spec, self.runner, self.store, self.watch, self.sweeps,
                               operator, self.publish, self.poll_s)  # fmt: skip
            self._active = run
            run.start()
        return run.progress

    def _problems(self, spec: AnyProtocol) -> list[str]:
        """Why this rig cannot run ``spec`` at all, each problem named by its field."""
        problems = spec.problems(self.frame_size())
        if not isinstance(spec, ProtocolSpec):
            if self.sweeps is None:
                return [*problems, f"this rig runs no {spec.kind} characterisation"]
            problems += self.sweeps.problems(spec)
            if isinstance(spec, FlowProtocol) and isinstance(self.flow, PumpFlow):
                problems += self.flow.problems(spec.rates_ul_min)
            return problems
        if spec.uses_flow() and self.flow is None:
            problems.append("flow_ul_min is set, but this rig has no pump")
        elif isinstance(self.flow, PumpFlow):
            rates = [t.flow_ul_min for t in spec.trials if t.flow_ul_min is not None]
            problems += self.flow.problems(rates)
        return problems

    def get(self, protocol_id: int) -> ProtocolRecord:
        run = self._active
        if run is not None and run.id == protocol_id:
            return run.record()
        text = self.store.get_protocol(protocol_id)
        if text is None:
            raise UnknownProtocol(protocol_id)
        return ProtocolRecord.model_validate_json(text)

    def list(self, limit: int = 100, offset: int = 0) -> list[ProtocolProgress]:
        """The protocols, newest first (the running one as it is now)."""
        out = [ProtocolRecord.model_validate_json(t).progress
               for t in self.store.list_protocols(limit, offset)]  # fmt: skip
        run = self._active
        return [run.progress if run is not None and p.id == run.id else p for p in out]

    def running(self, protocol_id: int) -> ProtocolThread:
        """The running protocol ``protocol_id`` (:class:`UnknownProtocol`,
        :class:`ProtocolEnded`)."""
        active = self._active
        if active is None or active.id != protocol_id:
            self.get(protocol_id)  # 404 when there is no such protocol at all
            raise ProtocolEnded(f"protocol {protocol_id} is not running")
        if active.ended:
            raise ProtocolEnded(f"protocol {protocol_id} has ended: {active.progress.state}")
        return active

    def close(self, timeout: float = 15.0) -> None:
        """Abort the running protocol (its run ends, the coils go to zero) and wait for it."""
        run = self._active
        if run is not None and not run.ended:
            run.abort("shutdown")
            run.join(timeout)
