"""The served rig as a sweep's :class:`~backend.characterise.field_rig.FieldRig`: the
dashboard's speed-model wizard and the characterisation protocols drive it.

Each hold is a field test of the runner (:meth:`backend.loop.runner.Runner.start_field_test`:
the coil path of manual drive and the Field test panel, the E-stop latch checked under the
coil lock, and a timer that zeroes the coils at the step's limit whatever the sweep's thread
does).  The frames are the runner's own, handed over by :meth:`RunnerFieldRig.on_frame` (it
only queues), so the camera has one reader; each is timed by the rig's frame clock
(:meth:`backend.rig.Rig.frame_time`: capture times, or world steps on the sim rig).  On each
frame of a step the rig checks that the step's own field still holds the coils, and says
why not: the E-stop, a run that started, another field test, the step's time limit.  An
operator's pause, skip or abort ends the step under way at once (:meth:`interrupt`).
"""

from __future__ import annotations

import contextlib
import queue
import threading
from collections.abc import Callable

from backend.characterise.field_rig import StepInterrupted, TrackedFrame
from backend.loop.field_test import MAX_FIELD_TEST_S, FieldTestInfo
from backend.loop.runner import Runner
from backend.loop.status import ActionRejected
from backend.messages import RunState
from backend.telemetry import TelemetryMessage
from backend.vision.types import RobotState
from hardware.protocols import FieldCommand, Frame

#: No frame for this long during a sweep ends it [s].
FRAME_TIMEOUT_S = 3.0
#: How long a sweep waits for the runner to apply a step [s].
ACTION_TIMEOUT_S = 10.0


class SweepEnded(RuntimeError):
    """The sweep cannot go on (the reason is the operator's)."""


class RunnerFieldRig:
    """Holds fields through ``runner``'s field tests (started for ``client``) and measures
    the frames :meth:`on_frame` is given; one sweep at a time (:meth:`open`, :meth:`close`)."""

    def __init__(
        self,
        runner: Runner,
        frame_time: Callable[[Frame], float] = lambda frame: frame.t_capture,
        client: str | None = None,
    ) -> None:
        self.runner, self.frame_time, self.client = runner, frame_time, client
        self._frames: queue.Queue[TrackedFrame] = queue.Queue(maxsize=1000)
        self._collecting = False
        self._held: FieldTestInfo | None = None
        self._lock = threading.Lock()
        self._interrupt: BaseException | None = None

    # -- the loop's side ------------------------------------------------------------------

    def on_frame(self, frame: Frame, message: TelemetryMessage) -> None:
        """Every processed frame (from the runner's observer): queued while a sweep runs."""
        if not self._collecting:
            return
        tracked = message.robot_state is RobotState.TRACKING
        seen = TrackedFrame(self.frame_time(frame), message.robot_xy if tracked else None,
                            int(frame.image.shape[1]))  # fmt: skip
        with contextlib.suppress(queue.Full):  # a stalled sweep fails on its own timeout
            self._frames.put_nowait(seen)

    # -- the sweep's side -----------------------------------------------------------------

    def open(self, client: str | None = None) -> None:
        """Start collecting frames for a sweep (for ``client``, who the field tests are for)."""
        self.client = client
        self.clear_interrupt()
        self._collecting = True

    def close(self) -> None:
        """Stop collecting, with the coils at zero."""
        self._collecting = False
        self.zero()
        self._drain()

    def hold(self, command: FieldCommand, frames: int) -> None:
        self._raise_if_interrupted()
        limit = min(MAX_FIELD_TEST_S, 5.0 + 4.0 * frames / max(self.runner.status.fps, 5.0))
        self._drain()
        try:
            held = self.runner.start_field_test(command, limit, self.client, log=False)
            self._held = held.result(ACTION_TIMEOUT_S)
        except ActionRejected as exc:
            raise SweepEnded(f"{exc} at {command.frequency:g} Hz") from None
        except TimeoutError:
            raise SweepEnded(f"the runner did not apply the field within {ACTION_TIMEOUT_S:g} s"
                             ) from None  # fmt: skip

    def zero(self) -> None:
        self._held = None
        self.runner.stop_field_test(self.client, log=False)

    def next_frame(self) -> TrackedFrame:
        """The next frame (with no field held: a fresh one, taken from now)."""
        if self._held is None:
            self._drain()
        try:
            item = self._frames.get(timeout=FRAME_TIMEOUT_S)
        except queue.Empty:
            raise SweepEnded(f"no frame for {FRAME_TIMEOUT_S:g} s{self._at()}") from None
        self._check()
        return item

    def interrupt(self, exc: BaseException | None = None) -> None:
        """End the step under way now (from any thread): the coils go to zero here, and the
        sweep's next frame raises ``exc`` (default :class:`StepInterrupted`)."""
        with self._lock:
            self._interrupt = exc or StepInterrupted()
        self.runner.stop_field_test(self.client, log=False)

    def clear_interrupt(self) -> None:
        """Forget an interruption that has not been raised (its request is being handled)."""
        with self._lock:
            self._interrupt = None

    def _raise_if_interrupted(self) -> None:
        with self._lock:
            exc, self._interrupt = self._interrupt, None
        if exc is not None:
            raise exc

    def _check(self) -> None:
        """The step's own field still holds the coils (else why not)."""
        self._raise_if_interrupted()
        held = self._held
        if held is None:
            return
        current = self.runner.field_test
        if current is held:
            return
        at = self._at()
        if current is not None:
            raise SweepEnded(f"another field test took the coils{at}")
        st = self.runner.status
        if st.estop:
            raise SweepEnded(f"E-stop{at}")
        if st.state != RunState.IDLE:
            raise SweepEnded(f"a run started{at}")
        raise SweepEnded(f"the field ended{at} (zeroed, or the step's time limit)")

    def _at(self) -> str:
        held = self._held
        return "" if held is None else f" at {held.command.frequency:g} Hz"

    def _drain(self) -> None:
        while True:
            try:
                self._frames.get_nowait()
            except queue.Empty:
                return
