"""The speed-model wizard (issue #17): ``parkour calibrate speed`` on the served rig, from the
dashboard.

With the robot selected on an idle rig, :meth:`SpeedWizard.start` sweeps the rotation
frequency on a thread of its own.  Each step is a field test (the same coil path as manual
drive and the Field test panel: the E-stop latch is checked under the coil lock, and a timer
zeroes the coils at the step's limit whatever this thread does): it rolls the robot along ±x,
toward the middle of the frame from where the robot is (so it stays in view, clear of the
side walls), discards ``settle_frames`` frames, fits the
tracked positions of ``frames`` frames against the times they were taken (the rig's frame
clock, :meth:`backend.rig.Rig.frame_time`: the capture time, or world steps on the sim rig;
:func:`backend.characterise.speed_sweep.speed_along`) and zeroes the coils.  The frames are
the runner's own, handed over by :meth:`on_frame` (it only queues), so the camera is read by
the loop alone.  After the last step the speeds are fitted with κ and f_so
(:func:`backend.characterise.speed_model.fit_speed_model`, paper Fig. 8D) and the wizard
waits for Accept (the model goes to the navigator, the simulator and the saved operator state,
and into every later run's parameters) or Discard.  The E-stop, a run that starts, a lost
robot, a missing frame or a cancel end the sweep with the coils at zero and the reason.
Every change is pushed to the pages (``op: speedCalibration``).
"""

from __future__ import annotations

import contextlib
import logging
import math
import queue
import threading
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Literal

from backend.characterise.speed_model import (
    FIG_8D_KAPPA,
    FIG_8D_RADIUS_UM,
    FIG_8D_STEP_OUT_HZ,
    FitError,
    SpeedFit,
    fit_speed_model,
)
from backend.characterise.speed_sweep import RobotNotTracked, SpeedSample, speed_along
from backend.loop.contract import SpeedModel
from backend.loop.field_test import MAX_FIELD_TEST_S, FieldTestInfo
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
from backend.vision.types import RobotState
from hardware.protocols import FieldCommand, Frame

log = logging.getLogger(__name__)
#: No frame for this long during a step fails the sweep [s].
FRAME_TIMEOUT_S = 3.0
#: How long the wizard waits for the runner to apply a step [s].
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


class SweepEnded(RuntimeError):
    """The sweep cannot go on (the reason is the operator's)."""


@dataclass(frozen=True, slots=True)
class _Seen:
    seq: int
    t: float  # when it was taken [s] (the rig's frame clock)
    robot: tuple[float, float] | None  # tracked centre [px], None when not tracked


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
        self.apply_model, self.frame_time = apply_model, frame_time
        self._lock = threading.Lock()
        self._plan = SweepPlan((), 0.0, 0, 0, default_radius_um)
        self._phase: Phase = "idle"
        self._samples: list[SpeedSample] = []
        self._fit: SpeedFit | None = None
        self._error: str | None = None
        self._client: str | None = None
        self._frames: queue.Queue[_Seen] = queue.Queue(maxsize=1000)
        self._collecting = False
        self._cancel = threading.Event()
        self._thread: threading.Thread | None = None

    # -- the loop's side ------------------------------------------------------------------

    def on_frame(self, frame: Frame, message: TelemetryMessage) -> None:
        """Every processed frame (the runner's observer): queued while a step measures."""
        if not self._collecting:
            return
        tracked = message.robot_state is RobotState.TRACKING
        seen = _Seen(frame.seq, self.frame_time(frame), message.robot_xy if tracked else None)
        with contextlib.suppress(queue.Full):  # a stalled sweep fails on its own timeout
            self._frames.put_nowait(seen)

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
            self._cancel.clear()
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
            self._cancel.set()
            self.runner.stop_field_test(self._client, log=False)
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
            thread.join(timeout=ACTION_TIMEOUT_S + FRAME_TIMEOUT_S)

    # -- the sweep ------------------------------------------------------------------------

    def _work(self) -> None:
        plan, client = self._plan, self._client
        phase: Phase = "failed"
        error: str | None = None
        try:
            for f in plan.frequencies_hz:
                sample = self._step(plan, f, self._toward_middle())
                with self._lock:
                    self._samples.append(sample)
                self._push()
            with self._lock:
                samples = list(self._samples)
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
            self._collecting = False
            self.runner.stop_field_test(client, log=False)  # coils at zero, whatever happened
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

    def _step(self, plan: SweepPlan, frequency: float, heading: float) -> SpeedSample:
        if self._cancel.is_set():
            raise SweepEnded(self._error or "cancelled")
        frames = plan.settle_frames + plan.frames
        limit = min(MAX_FIELD_TEST_S, 5.0 + 4.0 * frames / max(self.runner.status.fps, 5.0))
        command = FieldCommand.roll_toward(heading, frequency, plan.amplitude_mt)
        self._drain()
        self._collecting = True
        held = self.runner.start_field_test(command, limit, self._client, log=False)
        info = held.result(ACTION_TIMEOUT_S)
        times: list[float] = []
        positions: list[tuple[float, float]] = []
        seen = 0
        while len(times) < plan.frames:
            try:
                item = self._frames.get(timeout=FRAME_TIMEOUT_S)
            except queue.Empty:
                raise SweepEnded(
                    f"no frame for {FRAME_TIMEOUT_S:g} s at {frequency:g} Hz"
                ) from None
            self._check(frequency, info)
            seen += 1
            if seen <= plan.settle_frames:
                continue
            if item.robot is None:
                raise RobotNotTracked(f"robot lost at {frequency:g} Hz")
            times.append(item.t)
            positions.append(item.robot)
        self._collecting = False
        self.runner.stop_field_test(self._client, log=False)
        speed = speed_along(times, positions, heading) * self.um_per_px()
        return SpeedSample(frequency, heading, speed, len(times))

    def _toward_middle(self) -> float:
        """+x [rad 0] when the robot is left of the frame's middle, else −x [rad π]."""
        st = self.runner.status
        if st.robot is None or st.frame_size is None:
            return 0.0
        return 0.0 if st.robot[0] < st.frame_size[0] / 2 else math.pi

    def _check(self, frequency: float, info: FieldTestInfo) -> None:
        """The step's own field (``info``) still holds the coils (else why not)."""
        if self._cancel.is_set():
            raise SweepEnded(self._error or "cancelled")
        current = self.runner.field_test
        if current is info:
            return
        if current is not None:
            raise SweepEnded(f"another field test took the coils at {frequency:g} Hz")
        st = self.runner.status
        if st.estop:
            raise SweepEnded(f"E-stop at {frequency:g} Hz")
        if st.state != RunState.IDLE:
            raise SweepEnded(f"a run started at {frequency:g} Hz")
        raise SweepEnded(f"the field ended at {frequency:g} Hz (zeroed, or the step's time limit)")

    def _drain(self) -> None:
        while True:
            try:
                self._frames.get_nowait()
            except queue.Empty:
                return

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
