"""The speed-model wizard (issue #17): ``parkour calibrate speed`` on the served rig, from the
dashboard.

With the robot selected on an idle rig, :meth:`SpeedWizard.start` sweeps the rotation
frequency on a thread of its own: the sweep of ``parkour characterise speed``
(:func:`backend.characterise.speed_sweep.sweep_speed`) on the served rig, where each step is
a field test of the runner measured on the runner's own frames
(:class:`backend.characterise.runner_rig.RunnerFieldRig`: :meth:`on_frame` only queues them,
so the camera is read by the loop alone).  After the last step the speeds are fitted with κ
and f_so (:func:`backend.characterise.speed_model.fit_speed_model`, paper Fig. 8D) and the
wizard waits for Accept (the model goes to the navigator, the simulator and the saved
operator state, and into every later run's parameters) or Discard.  The E-stop, a run that
starts, a lost robot, a missing frame or a cancel end the sweep with the coils at zero and the
reason.  Every change is pushed to the pages (``op: speedCalibration``).
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Literal

from backend.characterise.field_rig import RobotNotTracked
from backend.characterise.runner_rig import RunnerFieldRig, SweepEnded
from backend.characterise.speed_model import (
    FIG_8D_KAPPA,
    FIG_8D_RADIUS_UM,
    FIG_8D_STEP_OUT_HZ,
    FitError,
    SpeedFit,
    fit_speed_model,
)
from backend.characterise.speed_sweep import SpeedSample, SweepConfig, sweep_speed
from backend.loop.contract import SpeedModel
from backend.loop.runner import Runner
from backend.loop.status import ActionRejected
from backend.messages import EventKind, RunState, Severity
from backend.service.protocol import (
    SpeedCalibration,
    SpeedFitOut,
    SpeedModelOut,
    SpeedSampleOut,
)
from backend.telemetry import TelemetryMessage
from hardware.protocols import Frame

log = logging.getLogger(__name__)
#: How long the wizard waits for the runner to take the accepted model [s].
ACTION_TIMEOUT_S = 10.0
Phase = Literal["idle", "running", "fitted", "failed"]
REFERENCE = SpeedModelOut(
    kappa=FIG_8D_KAPPA, step_out_hz=FIG_8D_STEP_OUT_HZ, radius_um=FIG_8D_RADIUS_UM
)


@dataclass(frozen=True, slots=True)
class SweepPlan:
    """Frequencies [Hz], field amplitude B0 [mT], frames measured and discarded per step, and
    the bead radius R [µm] the fit uses."""

    frequencies_hz: tuple[float, ...]
    amplitude_mt: float
    frames: int
    settle_frames: int
    radius_um: float


def model_out(model: SpeedModel | None) -> SpeedModelOut | None:
    return None if model is None else SpeedModelOut(**asdict(model))


class SpeedWizard:
    """One sweep at a time; public methods are thread-safe and return quickly."""

    def __init__(
        self,
        runner: Runner,
        um_per_px: Callable[[], float],
        publish: Callable[[SpeedCalibration], None],
        apply_model: Callable[[SpeedModel | None], None],
        default_radius_um: float,
        frame_time: Callable[[Frame], float] = lambda frame: frame.t_capture,
    ) -> None:
        self.runner, self.um_per_px, self.publish = runner, um_per_px, publish
        self.apply_model = apply_model
        self._rig = RunnerFieldRig(runner, frame_time)
        self._lock = threading.Lock()
        self._plan = SweepPlan((), 0.0, 0, 0, default_radius_um)
        self._phase: Phase = "idle"
        self._samples: list[SpeedSample] = []
        self._fit: SpeedFit | None = None
        self._error: str | None = None
        self._client: str | None = None
        self._thread: threading.Thread | None = None

    # -- the loop's side ------------------------------------------------------------------

    def on_frame(self, frame: Frame, message: TelemetryMessage) -> None:
        """Every processed frame (the runner's observer): queued while a sweep runs."""
        self._rig.on_frame(frame, message)

    # -- the operator's side --------------------------------------------------------------

    def status(self) -> SpeedCalibration:
        with self._lock:
            plan, fit = self._plan, self._fit
            return SpeedCalibration(
                op="speedCalibration",
                t=time.time(),
                phase=self._phase,
                frequencies_hz=list(plan.frequencies_hz),
                amplitude_mt=plan.amplitude_mt,
                radius_um=plan.radius_um,
                samples=[SpeedSampleOut(**asdict(s)) for s in self._samples],
                fit=None if fit is None else SpeedFitOut(**asdict(fit)),
                error=self._error,
                client=self._client,
                model=model_out(self.runner.status.speed_model),
                reference=REFERENCE,
            )

    def start(self, plan: SweepPlan, client: str | None) -> SpeedCalibration:
        """Start a sweep (ActionRejected: one is running, the E-stop is latched, the rig is
        not idle or no robot is selected)."""
        st = self.runner.status
        if st.estop:
            raise ActionRejected("E-stop is latched: clear it first")
        if st.state != RunState.IDLE:
            raise ActionRejected(f"a speed calibration needs an idle rig, not {st.state}")
        if st.robot is None:
            raise ActionRejected("select the robot first")
        with self._lock:
            if self._phase == "running":
                raise ActionRejected("a speed calibration is already running")
            if self.runner.field_test is not None:
                raise ActionRejected("a field test holds the coils: zero it first")
            self._plan, self._phase, self._client = plan, "running", client
            self._samples, self._fit, self._error = [], None, None
            self._rig.open(client)
            self._thread = threading.Thread(target=self._work, name="speed-wizard", daemon=True)
            self._thread.start()
        freqs = ", ".join(f"{f:g}" for f in plan.frequencies_hz)
        self._event(f"speed calibration started: {freqs} Hz at {plan.amplitude_mt:g} mT", client)
        return self._push()

    @property
    def running(self) -> bool:
        """A sweep holds (or is about to hold) the coils."""
        return self._phase == "running"

    def cancel(self, reason: str = "cancelled") -> bool:
        """End a running sweep (the coils go to zero now); False when none was running."""
        with self._lock:
            running = self._phase == "running"
            if running:
                self._error = reason
        if running:
            self._rig.interrupt(SweepEnded(reason))  # the coils go to zero now
        return running

    def accept(self, client: str | None) -> SpeedModel:
        """Use the fit from now on (ActionRejected: no fit waits for it)."""
        with self._lock:
            fit, plan = self._fit, self._plan
            if self._phase != "fitted" or fit is None:
                raise ActionRejected(
                    f"no fitted speed model to accept (the wizard is {self._phase})"
                )
        model = SpeedModel(fit.kappa, fit.step_out_hz, plan.radius_um, round(time.time(), 3))
        self._use(model)  # a runner that does not answer leaves the fit waiting
        with self._lock:
            self._phase, self._samples, self._fit = "idle", [], None
        self._push()
        self._event(
            f"speed model accepted: κ {fit.kappa:.4f}, f_so {fit.step_out_hz:.1f} Hz "
            f"(R {plan.radius_um:g} µm)", client, kappa=fit.kappa, step_out_hz=fit.step_out_hz,
        )  # fmt: skip
        return model

    def reset(self) -> None:
        """Back to the rig's own speed model."""
        self._use(None)
        self._push()

    def _use(self, model: SpeedModel | None) -> None:
        """The navigator (the runner's pipeline) and the simulator roll by ``model`` (None: the
        rig's own); the saver files it from the runner's status."""
        self.runner.set_speed_model(model).result(ACTION_TIMEOUT_S)
        self.apply_model(model)

    def discard(self) -> SpeedCalibration:
        """Forget the sweep and its fit (ActionRejected while one runs: cancel it first)."""
        with self._lock:
            if self._phase == "running":
                raise ActionRejected("a speed calibration is running: cancel it first")
            self._phase, self._samples, self._fit, self._error = "idle", [], None, None
        return self._push()

    def close(self) -> None:
        self.cancel("shutdown")
        thread = self._thread
        if thread is not None:
            thread.join(timeout=2 * ACTION_TIMEOUT_S)

    # -- the sweep ------------------------------------------------------------------------

    def _work(self) -> None:
        plan, client = self._plan, self._client
        phase: Phase = "failed"
        error: str | None = None
        config = SweepConfig(plan.frequencies_hz, plan.amplitude_mt, plan.frames,
                             plan.settle_frames)  # fmt: skip
        try:
            samples = sweep_speed(self._rig, self.um_per_px(), config, self._sampled)
            fit = fit_speed_model(
                [s.frequency_hz for s in samples], [s.speed_um_s for s in samples], plan.radius_um
            )
            with self._lock:
                self._fit = fit
            phase = "fitted"
        except (SweepEnded, RobotNotTracked, ActionRejected, FitError) as exc:
            error = str(exc)
        except Exception as exc:  # a defect: the coils still go to zero, and it is said
            log.exception("the speed calibration failed")
            error = f"{type(exc).__name__}: {exc}"
        finally:
            self._rig.close()  # coils at zero, whatever happened
        with self._lock:
            self._phase = phase
            if phase == "failed":
                self._error = self._error or error
            error, fitted = self._error, self._fit
        if fitted is not None:
            what = (f"speed calibration fitted: κ {fitted.kappa:.4f}, f_so "
                    f"{fitted.step_out_hz:.1f} Hz, RMS {fitted.rms_um_s:.1f} µm/s; "
                    "coils at zero")  # fmt: skip
            self._event(what, client)
        else:
            self._event(f"speed calibration failed: {error}; coils at zero", client,
                        severity=Severity.WARNING)  # fmt: skip
        self._push()

    def _sampled(self, sample: SpeedSample) -> None:
        with self._lock:
            self._samples.append(sample)
        self._push()

    def _push(self) -> SpeedCalibration:
        message = self.status()
        try:
            self.publish(message)
        except Exception:  # the pages miss one update; GET still answers
            log.exception("pushing the speed calibration failed")
        return message

    def _event(
        self, message: str, client: str | None, severity: Severity = Severity.INFO, **data: float
    ) -> None:
        self.runner.event(EventKind.SPEED_CALIBRATION, severity, message, client, **data)
