"""Run a protocol unattended: each repeat of each trial is one ordinary run of the
:class:`~backend.loop.runner.Runner`, started and stopped through its public API exactly as
the REST routes do, so every safety path (E-stop latch, lost robot, faults, coils to zero)
is the runner's own.

For each repeat the protocol's thread rests (the runner idle, so the coils are at zero),
sets the trial's flow (:class:`FlowSetter`), loop parameters, robot, targets and waypoints,
starts the run tagged with the protocol's id, trial and repeat (:class:`ProtocolTag`), and
watches it (every ``poll_s``): it ends the run ``fail`` at the time limit (the camera's
clock, paused time not counted) or past the collisions allowed
(:class:`~backend.experiments.watch.TrialWatch`); the runner itself fails it when the robot
is lost.  A failed repeat follows the trial's
:class:`~backend.experiments.spec.OnFailure` rule.  Pause, resume, skip and abort are requests
the thread honours within ``poll_s``.  The E-stop (anyone may press it) ends the run
``abort: E-stop`` on the runner and aborts the protocol; nothing here is on its path.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from typing import Any

from backend.experiments.flow import FlowSetter, NoPump
from backend.experiments.progress import (
    FAILURES,
    Attempt,
    Current,
    Outcome,
    ProtocolProgress,
    ProtocolState,
    estimate_eta,
)
from backend.experiments.spec import OnFailure, PreviousRobot, ProtocolSpec, TrialSpec
from backend.experiments.thread import ACTION_TIMEOUT_S, NotStarted, ProtocolThread
from backend.experiments.watch import TrialWatch, polyline_length
from backend.loop.contract import OperatorError
from backend.loop.runner import Runner
from backend.loop.status import ActionRejected
from backend.messages import ExitStatus, RunState
from backend.recording.store import ProtocolTag, Store

log = logging.getLogger(__name__)


class Halted(Exception):
    """The protocol cannot go on, e.g. the pump refused the flow (the reason is the message)."""


class ProtocolRun(ProtocolThread):
    """One protocol of trials on its own thread (:meth:`start`); public methods are
    thread-safe."""

    spec: ProtocolSpec

    def __init__(
        self,
        protocol_id: int,
        spec: ProtocolSpec,
        runner: Runner,
        store: Store,
        watch: TrialWatch,
        operator: str | None = None,
        flow: FlowSetter | None = None,
        publish: Callable[[ProtocolProgress], None] | None = None,
        poll_s: float = 0.02,
    ) -> None:
        progress = ProtocolProgress(
            id=protocol_id, name=spec.name, state=ProtocolState.RUNNING, operator=operator,
            started_at=time.time(), n_trials=len(spec.trials), n_repeats=spec.n_repeats, done=0,
        )  # fmt: skip
        super().__init__(protocol_id, spec, runner, store, watch, progress, publish, poll_s)
        self.flow = flow or NoPump()
        self._first = True
        self._applied: bool | None = False  # the pause request last applied to the run

    def resume(self) -> None:
        """Resume the protocol, and its run however it was paused."""
        with self._lock:
            self._applied = None  # resume the run even if the pause was not this protocol's
        super().resume()

    # -- the protocol's thread ---------------------------------------------------------------

    def _main(self) -> None:
        try:
            state, reason = self._trials()
        except Halted as exc:
            state, reason = ProtocolState.STOPPED, str(exc)
        except Exception as exc:  # a bug: end the protocol, never leave a run behind
            log.exception("protocol %d failed", self.id)
            self._stop_active(f"protocol {self.id} failed: {exc}", ExitStatus.FAIL)
            state, reason = ProtocolState.STOPPED, f"internal error: {type(exc).__name__}: {exc}"
        self._finish(state, reason)

    def _trials(self) -> tuple[ProtocolState, str]:
        for k, trial in enumerate(self.spec.trials):
            repeat = 0
            while repeat < trial.repeats:
                ended = self._repeat(k, trial, repeat)
                if ended is not None:
                    return ended
                if self._skip_rest_of(k, trial, repeat):
                    break
                repeat += 1
        return ProtocolState.COMPLETED, f"all {self.spec.n_repeats} repeats ran"

    def _repeat(self, k: int, trial: TrialSpec, repeat: int) -> tuple[ProtocolState, str] | None:
        """Run one repeat (and its retries); the protocol's end when it ends here."""
        attempt = 0
        while True:
            outcome, reason = self._attempt(k, trial, repeat, attempt)
            if outcome is Outcome.ABORTED:
                return ProtocolState.ABORTED, reason
            if outcome not in FAILURES:
                break
            rule = trial.on_failure
            if rule is OnFailure.RETRY and attempt < trial.retries:
                attempt += 1
                continue
            if rule is OnFailure.STOP:
                why = f"trial {k} repeat {repeat} {outcome}: {reason} (rule: stop)"
                return ProtocolState.STOPPED, why
            break
        self._update(done=self.progress.done + 1)
        return None

    def _skip_rest_of(self, k: int, trial: TrialSpec, repeat: int) -> bool:
        """After a failed repeat of a ``skip`` trial, file its remaining repeats as skipped."""
        last = self.progress.attempts[-1]
        if trial.on_failure is not OnFailure.SKIP or last.outcome not in FAILURES:
            return False
        for r in range(repeat + 1, trial.repeats):
            why = f"repeat {repeat} {last.outcome} (rule: skip the trial)"
            self._file(Attempt(trial=k, repeat=r, outcome=Outcome.SKIPPED, reason=why))
            self._update(done=self.progress.done + 1)
        return True

    def _attempt(self, k: int, trial: TrialSpec, repeat: int, attempt: int) -> tuple[Outcome, str]:
        current = Current(trial=k, repeat=repeat, attempt=attempt, run_id=None, elapsed_s=0.0)
        self._update(current=current)
        ended = self._rest(trial.rest_s if not self._first else 0.0)
        self._first = False
        if ended is not None:
            return self._file(Attempt(trial=k, repeat=repeat, attempt=attempt,
                                      outcome=ended[0], reason=ended[1]))  # fmt: skip
        self._set_flow(k, trial, repeat, attempt)
        try:
            run_id = self._arm_and_start(k, trial, repeat)
        except NotStarted as exc:
            outcome = Outcome.ABORTED if self.runner.status.estop else Outcome.FAIL
            reason = f"not started: {exc}"
            return self._file(Attempt(trial=k, repeat=repeat, attempt=attempt,
                                      outcome=outcome, reason=reason))  # fmt: skip
        started = time.time()
        outcome, reason, elapsed = self._watch(k, trial, run_id, current)
        m = self.watch.measures()
        return self._file(
            Attempt(
                trial=k, repeat=repeat, attempt=attempt, run_id=run_id, outcome=outcome,
                reason=reason, started_at=started, ended_at=time.time(),
                duration_s=round(elapsed, 3), collisions=m.collisions,
                path_px=round(m.path_px, 1),
                plan_px=_round(m.plan_px),
                straight_px=None if m.start is None else round(
                    polyline_length([m.start, *trial.targets]), 1),
            )
        )  # fmt: skip

    def _arm_and_start(self, k: int, trial: TrialSpec, repeat: int) -> int:
        """Set the trial up on the runner and start its run (its id); :class:`NotStarted` when
        the runner refuses."""
        runner = self.runner
        try:
            params = trial.params.applied_to(runner.status.params, trial.controller)
            self._wait(runner.set_params(params, trial.stop.lost_robot_frames))
            self._select(trial.robot if repeat == 0 and not self._tried(k) else PreviousRobot())
            self._wait(runner.set_targets(list(trial.targets)))
            self._wait(runner.edit_points("waypoints", lambda _: list(trial.waypoints)))
            self.watch.begin(params.robot_radius)
            note = self._note(k, trial, repeat)
            tag = ProtocolTag(self.id, k, repeat)
            return self._wait(runner.start_run(self.progress.operator, note, protocol=tag))
        except (ActionRejected, OperatorError, TimeoutError, ValueError, OSError) as exc:
            raise NotStarted(str(exc) or type(exc).__name__) from exc

    def _set_flow(self, k: int, trial: TrialSpec, repeat: int, attempt: int) -> None:
        """Set the trial's flow, if it has one; a pump that refuses or does not answer halts
        the protocol (its attempt filed ``fail``), since every later trial would run at the
        wrong flow."""
        if trial.flow_ul_min is None:
            return
        try:
            self.flow.set_flow(trial.flow_ul_min)
        except Exception as exc:
            why = f"flow {trial.flow_ul_min:g} µL/min not set: {type(exc).__name__}: {exc}"
            self._file(Attempt(trial=k, repeat=repeat, attempt=attempt, outcome=Outcome.FAIL,
                               reason=why))  # fmt: skip
            raise Halted(why) from exc

    def _tried(self, k: int) -> bool:
        """Whether trial ``k`` already had an attempt (a retry keeps its robot)."""
        return any(a.trial == k for a in self.progress.attempts)

    def _note(self, k: int, trial: TrialSpec, repeat: int) -> str:
        name = f" ({trial.name})" if trial.name else ""
        flow = "" if trial.flow_ul_min is None else f", flow {trial.flow_ul_min:g} µL/min"
        return f"protocol {self.id} {self.spec.name}: trial {k}{name} repeat {repeat}{flow}"

    def _watch(
        self, k: int, trial: TrialSpec, run_id: int, current: Current
    ) -> tuple[Outcome, str, float]:
        """Watch the run until it ends: (outcome, reason, seconds it ran by the camera's
        clock, pauses excluded)."""
        limit, ours = trial.stop.time_limit_s, None
        with self._lock:
            self._applied = False
        while True:
            st = self.runner.status
            elapsed = self.watch.measures().running_s
            if st.run_id != run_id:
                return (*self._ended(run_id, ours), elapsed)
            if ours is None:
                ours = self._limits(trial, elapsed, limit)
                if ours is not None:
                    self.runner.stop_run(ours[1], ours[2])
                else:
                    self._pause_or_resume(st.state)
            paused = st.state == RunState.PAUSED
            self._set_state(ProtocolState.PAUSED if paused else ProtocolState.RUNNING)
            m = self.watch.measures()
            self._update(
                current=current.model_copy(
                    update={"run_id": run_id, "elapsed_s": round(elapsed, 2),
                            "collisions": m.collisions}
                )
            )  # fmt: skip
            self._tick()
            self._sleep()

    def _limits(
        self, trial: TrialSpec, elapsed: float, limit: float
    ) -> tuple[Outcome, str, ExitStatus] | None:
        """Why this protocol ends the run now (outcome, the run's reason and status), if so."""
        req = self._requests()
        if req.abort is not None:
            return Outcome.ABORTED, f"protocol {self.id} aborted: {req.abort}", ExitStatus.ABORT
        if req.skip is not None:
            self._request(skip=None)
            return Outcome.SKIPPED, f"protocol {self.id}: skipped by {req.skip}", ExitStatus.ABORT
        if elapsed >= limit:
            return Outcome.TIMEOUT, f"protocol {self.id}: time limit {limit:g} s", ExitStatus.FAIL
        cap, seen = trial.stop.max_collisions, self.watch.measures().collisions
        if cap is not None and seen > cap:
            why = f"protocol {self.id}: {seen} collisions (at most {cap})"
            return Outcome.COLLISION, why, ExitStatus.FAIL
        return None

    def _pause_or_resume(self, state: RunState) -> None:
        """Apply a change of the operator's pause request to the run (a pause from elsewhere,
        e.g. the run's own Pause button, stands until someone resumes)."""
        with self._lock:
            want = self._req.pause
            if want == self._applied:
                return
            self._applied = want
        try:
            if want and state == RunState.RUNNING:
                self._wait(self.runner.pause())
            elif not want and state == RunState.PAUSED:
                self._wait(self.runner.resume())
        except (ActionRejected, TimeoutError):
            pass  # the run ended in between: the next poll sees it

    def _ended(
        self, run_id: int, ours: tuple[Outcome, str, ExitStatus] | None
    ) -> tuple[Outcome, str]:
        """The outcome of a run that ended: ours when this protocol stopped it, else from its
        record (success, the robot lost, the E-stop, a fault)."""
        run = self._final_record(run_id)
        status, reason = run.get("status"), str(run.get("reason") or "")
        if ours is not None and status != ExitStatus.SUCCESS:
            return ours[0], ours[1]
        if status == ExitStatus.SUCCESS:
            return Outcome.SUCCESS, reason
        if reason in ("E-stop", "shutdown"):
            return Outcome.ABORTED, reason
        if reason.startswith("robot lost"):
            return Outcome.LOST, reason
        return Outcome.FAIL, f"{status}: {reason}"

    def _final_record(self, run_id: int) -> dict[str, Any]:
        """The run's record once its end is filed.  The runner lets go of a run just before it
        files the end, in the same step of its worker, so a poll can fall between the two (on a
        loaded machine, for a while): until ACTION_TIMEOUT_S it waits for the status to leave
        ``running``."""
        deadline = time.monotonic() + ACTION_TIMEOUT_S
        while True:
            run = self.store.get_run(run_id) or {}
            if run.get("status") != "running" or time.monotonic() >= deadline:
                return run
            time.sleep(self.poll_s)

    def _stop_active(self, why: str, status: ExitStatus) -> None:
        """Stop the run of this protocol, if one is active, and wait for it to end."""
        run_id = self.runner.status.run_id
        if run_id is None or run_id not in {a.run_id for a in self._runs()}:
            return
        self.runner.stop_run(why, status)
        deadline = time.monotonic() + ACTION_TIMEOUT_S
        while self.runner.status.run_id == run_id and time.monotonic() < deadline:
            time.sleep(self.poll_s)

    def _runs(self) -> list[Current | Attempt]:
        p = self.progress
        return [*p.attempts, *([p.current] if p.current else [])]

    def _finish(self, state: ProtocolState, reason: str) -> None:
        if self.spec.uses_flow():
            try:
                self.flow.set_flow(0.0)
            except Exception as exc:
                log.error("protocol %d: the flow could not be stopped: %s", self.id, exc)
        self._finished(state, reason)

    def _eta(self, progress: ProtocolProgress) -> float:
        return estimate_eta(self.spec, progress)


def _round(value: float | None, digits: int = 3) -> float | None:
    return None if value is None else round(value, digits)
