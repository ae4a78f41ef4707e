"""Run a characterisation protocol unattended on the served rig (issue #20, paper Fig. 8D and
8G): the sweeps of ``parkour characterise`` (:func:`backend.characterise.speed_sweep.sweep_speed`,
:func:`backend.characterise.flow_sweep.sweep_flow`), each step a field test of the runner
measured on the runner's own frames (:class:`backend.characterise.runner_rig.RunnerFieldRig`,
fed by the protocol's :class:`~backend.experiments.watch.TrialWatch`), then the fit.

The protocol's thread selects the robot, then before each step rests ``rest_s`` with the
coils at zero (the runner idle), and honours the operator's requests: a pause holds the
sweep between steps (the pump stopped), a skip files the step ``skipped``, an abort ends the
protocol; a request made during a step ends it at once, with the coils at zero, and a paused
step is measured afresh on resume.  The E-stop ends the step's field test on the runner and
aborts the protocol; a lost robot, a run or field test that takes the coils, or a pump that
fails stop it.  The points measured so far are fitted whatever the end, and the pump is
stopped at the end.  Each step is an attempt of the protocol's one trial, with no run.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass

from backend.characterise.field_rig import RobotNotTracked
from backend.characterise.flow_model import FitError as FlowFitError
from backend.characterise.flow_model import fit_flow_model
from backend.characterise.flow_sweep import (
    FlowPump,
    FlowRig,
    FlowSample,
    FlowSweepConfig,
    sweep_flow,
)
from backend.characterise.runner_rig import RunnerFieldRig, SweepEnded
from backend.characterise.speed_model import FitError as SpeedFitError
from backend.characterise.speed_model import fit_speed_model
from backend.characterise.speed_sweep import SpeedSample, SweepConfig, sweep_speed
from backend.experiments.progress import (
    Attempt,
    Current,
    Outcome,
    ProtocolProgress,
    ProtocolState,
)
from backend.experiments.spec import FlowProtocol, SpeedProtocol, SweepProtocol
from backend.experiments.sweep_result import (
    FlowPoint,
    FlowResult,
    SpeedPoint,
    SpeedResult,
    flow_parameters,
    flow_point,
    speed_parameters,
    speed_point,
)
from backend.experiments.thread import NotStarted, ProtocolThread
from backend.experiments.watch import TrialWatch
from backend.loop.pump_control import PumpControl
from backend.loop.runner import Runner
from backend.loop.status import ActionRejected
from backend.recording.store import Store
from backend.rig import Rig
from hardware.protocols import DeviceFault, Frame

log = logging.getLogger(__name__)
Point = tuple[float, float]


@dataclass(frozen=True, slots=True)
class SweepContext:
    """What a characterisation needs of the rig besides the runner: the image scale [µm/px]
    now, the rig's frame clock [s], the bead radius R [µm], the pump (None: none), the
    channel's mean flow speed ū [µm/s] of a rate [µL/min] (None: its cross-section is
    unknown) and the flow profile φ at an image point [-] (1 when the rig cannot tell)."""

    um_per_px: Callable[[], float]
    frame_time: Callable[[Frame], float]
    radius_um: float
    pump: FlowPump | None = None
    mean_speed: Callable[[float], float | None] | None = None
    profile: Callable[[Point], float] | None = None

    def problems(self, spec: SweepProtocol) -> list[str]:
        """Why this rig cannot run ``spec`` (a flow sweep needs a pump and ū)."""
        if not isinstance(spec, FlowProtocol):
            return []
        if self.pump is None:
            return ["a flow characterisation needs a pump, and this rig has none"]
        if self.mean_speed is None or self.mean_speed(1.0) is None:
            return ["the channel's cross-section is unknown, so ū = Q/A cannot be computed"]
        return []


def sweep_context(
    runner: Runner, rig: Rig, pump: PumpControl | None, flow: FlowPump | None
) -> SweepContext:
    """The context of ``rig`` served by ``runner``, with its pump on its own thread (``flow``:
    the protocols' handle on it): its scale now, frame clock, bead radius, ū and φ."""
    return SweepContext(
        um_per_px=lambda: runner.status.um_per_px or rig.um_per_px,
        frame_time=rig.frame_time, radius_um=rig.robot_radius_um, pump=flow,
        mean_speed=None if pump is None else pump.mean_speed_um_s, profile=rig.flow_profile,
    )  # fmt: skip


class Aborted(Exception):
    """The operator, the E-stop or a shutdown ended the protocol (the reason)."""


class SweepRun(ProtocolThread):
    """One characterisation protocol on its own thread (:meth:`start`); public methods are
    thread-safe and return at once."""

    spec: SweepProtocol

    def __init__(
        self,
        protocol_id: int,
        spec: SweepProtocol,
        runner: Runner,
        store: Store,
        watch: TrialWatch,
        context: SweepContext,
        operator: str | None = None,
        publish: Callable[[ProtocolProgress], None] | None = None,
        poll_s: float = 0.02,
    ) -> None:
        progress = ProtocolProgress(
            id=protocol_id, kind=spec.kind, name=spec.name, state=ProtocolState.RUNNING,
            operator=operator, started_at=time.time(), n_trials=1, n_repeats=spec.n_steps,
            done=0,
        )  # fmt: skip
        super().__init__(protocol_id, spec, runner, store, watch, progress, publish, poll_s)
        self.context = context
        self.rig = RunnerFieldRig(runner, context.frame_time)
        self._in_step = False
        self._step_t0 = (0.0, 0.0)  # (epoch, monotonic) [s] when the step under way began
        self._durations: list[float] = []
        self._radius_um = context.radius_um
        if isinstance(spec, SpeedProtocol):
            self._radius_um = spec.radius_um or context.radius_um
            self._result = SpeedResult(radius_um=self._radius_um)
        else:
            self._result = FlowResult()

    # -- any thread: a request made during a step ends it now --------------------------------

    def pause(self) -> None:
        super().pause()
        self._interrupt()

    def skip(self, client: str | None) -> None:
        super().skip(client)
        self._interrupt()

    def abort(self, why: str) -> None:
        super().abort(why)
        self._interrupt()

    def _interrupt(self) -> None:
        if self._in_step:
            self.rig.interrupt()  # the coils go to zero here; the sweep asks the gate again

    # -- the protocol's thread ---------------------------------------------------------------

    def _main(self) -> None:
        self.rig.open(f"protocol {self.id}")
        self.watch.frame_listener = self.rig.on_frame
        try:
            state, reason = self._run()
        except Exception as exc:  # a bug: end the protocol with the coils at zero
            log.exception("protocol %d failed", self.id)
            state, reason = ProtocolState.STOPPED, f"internal error: {type(exc).__name__}: {exc}"
        finally:
            self.watch.frame_listener = None
            self.rig.close()
        state, reason = self._fit(state, reason)
        self._finished(state, reason)

    def _run(self) -> tuple[ProtocolState, str]:
        try:
            self._select(self.spec.robot)
            if isinstance(self.spec, SpeedProtocol):
                self._sweep_speed(self.spec)
            else:
                self._sweep_flow(self.spec)
        except Aborted as exc:
            return ProtocolState.ABORTED, str(exc)
        except (NotStarted, SweepEnded, RobotNotTracked, ActionRejected, DeviceFault,
                TimeoutError) as exc:  # fmt: skip
            if self.runner.status.estop:
                why = "E-stop"
                self._fail_step(Outcome.ABORTED, why)
                return ProtocolState.ABORTED, why
            why = str(exc) or type(exc).__name__
            self._fail_step(Outcome.LOST if isinstance(exc, RobotNotTracked) else Outcome.FAIL,
                            why)  # fmt: skip
            return ProtocolState.STOPPED, why
        return ProtocolState.COMPLETED, f"all {self.spec.n_steps} steps ran"

    def _sweep_speed(self, spec: SpeedProtocol) -> None:
        config = SweepConfig(tuple(spec.frequencies_hz), spec.amplitude_mt, spec.frames,
                             spec.settle_frames)  # fmt: skip

        def measured(sample: SpeedSample) -> None:
            self._add_point(speed_point(sample))

        sweep_speed(self.rig, self.context.um_per_px(), config, measured, self)

    def _sweep_flow(self, spec: FlowProtocol) -> None:
        ctx = self.context
        assert ctx.pump is not None and ctx.mean_speed is not None  # checked at the start
        mean_speed = ctx.mean_speed
        factor, profile = spec.profile_factor, ctx.profile

        def phi(point: Point) -> float:
            if factor is not None:
                return factor
            return 1.0 if profile is None else profile(point)

        rig = FlowRig(self.rig, ctx.pump, ctx.um_per_px(), lambda q: mean_speed(q) or 0.0, phi)
        config = FlowSweepConfig(
            tuple(spec.rates_ul_min), tuple(spec.frequencies_hz), spec.amplitude_mt,
            spec.frames, spec.settle_frames, math.radians(spec.axis_deg), spec.recentre_px,
        )  # fmt: skip

        def measured(sample: FlowSample) -> None:
            self._add_point(flow_point(sample))

        sweep_flow(rig, config, measured, self)

    def _add_point(self, point: SpeedPoint | FlowPoint) -> None:
        with self._lock:
            result = self._result
            assert result is not None
            self._result = result.model_copy(update={"points": [*result.points, point]})

    def _fit(self, state: ProtocolState, reason: str) -> tuple[ProtocolState, str]:
        """Fit the points measured (whatever the end); the reason says how it went."""
        with self._lock:
            result = self._result
        assert result is not None
        try:
            if isinstance(result, SpeedResult):
                pts = result.points
                fit = fit_speed_model([p.frequency_hz for p in pts],
                                      [p.speed_um_s for p in pts], self._radius_um)  # fmt: skip
                params, rms = speed_parameters(fit, self._radius_um), fit.rms_um_s
            else:
                fp = result.points
                flow = fit_flow_model(
                    [p.velocity_um_s for p in fp], [p.mean_speed_um_s for p in fp],
                    [p.leg == "upstream" for p in fp], [p.frequency_hz for p in fp],
                    [p.profile for p in fp],
                )  # fmt: skip
                params, rms = flow_parameters(flow), flow.rms_um_s
        except (SpeedFitError, FlowFitError) as exc:
            with self._lock:
                self._result = result.model_copy(update={"fit_error": str(exc)})
            return state, f"{reason}; not fitted: {exc}"
        with self._lock:
            self._result = result.model_copy(update={"parameters": params, "rms_um_s": rms})
        shown = ", ".join(f"{p.symbol} {p.value:.4g}" for p in params[:3])
        return state, f"{reason}; fitted: {shown}"

    # -- the sweep's gate (backend.characterise.field_rig.StepGate) -------------------------

    def before(self, step: int, label: str) -> bool:
        """Rest before the step (after the first), wait while paused; False: skip it."""
        self._in_step = False
        self.rig.clear_interrupt()  # a request made as the last step ended is handled here
        self._update(current=Current(trial=0, repeat=step, attempt=0, run_id=None,
                                     elapsed_s=0.0, label=label))  # fmt: skip
        ended = self._rest(self.spec.rest_s if step > 0 else 0.0)
        if ended is not None:
            outcome, why = ended
            if outcome is not Outcome.SKIPPED:
                raise Aborted(why)
            self._file(Attempt(trial=0, repeat=step, outcome=outcome, reason=f"{label}: {why}"))
            self._update(done=self.progress.done + 1)
            return False
        self._set_state(ProtocolState.RUNNING)
        self._step_t0 = (time.time(), time.monotonic())
        self._in_step = True
        return True

    def after(self, step: int, label: str, measured: str) -> None:
        self._in_step = False
        began, t0 = self._step_t0
        took = time.monotonic() - t0
        self._durations.append(took)
        self._file(Attempt(trial=0, repeat=step, outcome=Outcome.SUCCESS,
                           reason=f"{label}: {measured}", started_at=began,
                           ended_at=time.time(), duration_s=round(took, 3)))  # fmt: skip
        self._update(done=self.progress.done + 1)

    def _fail_step(self, outcome: Outcome, why: str) -> None:
        """File the step under way (if one was) with how it ended."""
        cur = self.progress.current
        if cur is None or any(a.repeat == cur.repeat for a in self.progress.attempts):
            return
        self._in_step = False
        self._file(Attempt(trial=0, repeat=cur.repeat, outcome=outcome,
                           reason=f"{cur.label}: {why}"))  # fmt: skip

    def _set_state(self, state: ProtocolState) -> None:
        if state is ProtocolState.PAUSED and self.progress.state is not state:
            self._stop_pump("paused")
        super()._set_state(state)

    def _stop_pump(self, why: str) -> None:
        pump = self.context.pump
        if isinstance(self.spec, FlowProtocol) and pump is not None:
            try:
                pump.stop()
            except Exception as exc:  # the next step sets the flow, and fails there
                log.error("protocol %d: the pump did not stop (%s): %s", self.id, why, exc)

    def _eta(self, progress: ProtocolProgress) -> float:
        """Steps left × the mean step so far (before the first: the frames at the rig's
        frame rate), plus their rests [s]."""
        if self._durations:
            per = sum(self._durations) / len(self._durations)
        else:
            legs = 2 if isinstance(self.spec, FlowProtocol) else 1
            fps = max(self.runner.status.fps, 5.0)
            per = legs * (self.spec.settle_frames + self.spec.frames) / fps + 1.0
        left = progress.n_repeats - progress.done
        return round(left * (per + self.spec.rest_s), 1)
