"""A field test (issue #17, the browser's ``parkour rig field``): one rotating or uniform field
held on an idle rig for a time limit, then zeroed by a timer thread of its own, whatever the
camera, the page or the link do.

:class:`FieldTimer` holds the test and its limit; the runner applies the command through the
coil path (E-stop latch checked under the coil lock, :meth:`FieldTimer.live` as its deadman)
and zeroes the coils when the test is stopped, replaced by a run, or runs out.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from backend.loop.status import MAX_AMPLITUDE_MT, MAX_FREQUENCY_HZ
from hardware.protocols import FieldCommand


def clamped(command: FieldCommand) -> FieldCommand:
    """``command`` within the rig's limits: 0 ≤ f ≤ ``MAX_FREQUENCY_HZ``, 0 ≤ B0 and every
    uniform component within ±``MAX_AMPLITUDE_MT``; a non-finite value makes it off."""
    values = (command.alpha, command.beta, command.frequency, command.amplitude,
              *(command.uniform or ()))  # fmt: skip
    if not all(math.isfinite(v) for v in values):
        return FieldCommand.off()
    uniform = command.uniform and tuple(
        min(max(b, -MAX_AMPLITUDE_MT), MAX_AMPLITUDE_MT) for b in command.uniform
    )
    return FieldCommand(
        alpha=command.alpha,
        beta=command.beta,
        frequency=min(max(command.frequency, 0.0), MAX_FREQUENCY_HZ),
        amplitude=min(max(command.amplitude, 0.0), MAX_AMPLITUDE_MT),
        uniform=None if uniform is None else (uniform[0], uniform[1], uniform[2]),
    )


def describe(command: FieldCommand) -> str:
    """The command in the event log's words and units."""
    parts = []
    if command.amplitude > 0.0:
        parts.append(
            f"B0 {command.amplitude:g} mT at {command.frequency:g} Hz, "
            f"α {math.degrees(command.alpha):.0f}°, β {math.degrees(command.beta):.0f}°"
        )
    if command.uniform is not None:
        bx, by, bz = command.uniform
        parts.append(f"uniform ({bx:g}, {by:g}, {bz:g}) mT")
    return " + ".join(parts) or "off"


#: The longest a field test may last [s]: long enough to watch a bead turn, short enough that
#: a forgotten test ends by itself.
MAX_FIELD_TEST_S = 30.0


@dataclass(frozen=True, slots=True)
class FieldTestInfo:
    """A field test: its command, who started it, and when it started and ends [monotonic s]."""

    command: FieldCommand
    client: str | None
    started: float
    until: float


class FieldTimer:
    """The running field test, zeroed by ``zero(reason)`` from a timer thread at its limit."""

    def __init__(
        self, zero: Callable[[str], None], clock: Callable[[], float] = time.monotonic
    ) -> None:
        self._zero, self._clock = zero, clock
        self._lock = threading.Lock()  # held for a few assignments only (the E-stop takes it)
        self._current: FieldTestInfo | None = None
        self._timer: threading.Timer | None = None
        self.expired = threading.Event()  # set when a test ran out (tests wait on it)

    @property
    def current(self) -> FieldTestInfo | None:
        """The test holding the coils, or None (none, or it ran out)."""
        info = self._current
        return info if info is not None and self._clock() < info.until else None

    def live(self) -> bool:
        return self.current is not None

    def start(self, command: FieldCommand, seconds: float, client: str | None) -> FieldTestInfo:
        """Start a test of ``seconds`` [s] (it replaces the running one, if any)."""
        if not 0.0 < seconds <= MAX_FIELD_TEST_S:
            raise ValueError(f"a field test lasts 0 < t ≤ {MAX_FIELD_TEST_S:g} s, not {seconds}")
        now = self._clock()
        info = FieldTestInfo(command, client, now, now + seconds)
        timer = threading.Timer(seconds, self._expire, args=(info,))
        timer.daemon = True
        with self._lock:
            old, self._timer, self._current = self._timer, timer, info
            self.expired.clear()
        if old is not None:
            old.cancel()
        timer.start()
        return info

    def stop(self) -> FieldTestInfo | None:
        """End the running test (the caller zeroes the coils); the one it ended, or None."""
        with self._lock:
            info, timer = self._current, self._timer
            self._current, self._timer = None, None
        if timer is not None:
            timer.cancel()
        return info

    def _expire(self, info: FieldTestInfo) -> None:
        with self._lock:
            if self._current is not info:
                return  # stopped or replaced meanwhile
            self._current, self._timer = None, None
        self._zero("field test time limit")
        self.expired.set()
