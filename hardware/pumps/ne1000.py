"""``NE1000Pump``: a New Era NE-1000 family syringe pump over RS-232 (implements
:class:`hardware.protocols.Pump`), in the basic mode of :mod:`hardware.pumps.wire`.

The constructor opens the port and shakes hands: ``VER`` (the pump may drop the very first
command after power-up, so every command is sent again once after a silent reply timeout) must
name an NE-series pump, a reset alarm left from power-up is acknowledged, then ``STP``,
``DIA`` (the syringe's inside diameter [mm], which sets the pump's rate limits) and ``VOL 0``
(pump until stopped).  :meth:`set_flow` sets ``RAT`` in the units that keep the most digits,
``DIR`` (``INF`` for a positive rate, ``WDR`` for a negative one; the pump is stopped first to
turn round) and ``RUN``; a rate the pump refuses is a :class:`PumpFault` naming ``?OOR``.

Every command waits at most ``reply_timeout`` for its reply, twice: a pump that stops
answering is a :class:`PumpFault` ("no reply from …") after about 2 × ``reply_timeout``, never
a hang, and :meth:`status` then says so (``ok=False``).  A serial error drops the port; the
next command opens it again.  Calls are serialised by a lock; the backend makes them on its
pump thread (:mod:`backend.loop.pump_control`), never on the loop's or the E-stop's.
"""

from __future__ import annotations

import contextlib
import math
import re
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import serial

from hardware.protocols import PumpFault, PumpStatus
from hardware.pumps.wire import ETX, STX, Prompt, Reply, WireError, encode, format_number
from hardware.pumps.wire import format_rate as format_rate
from hardware.pumps.wire import parse as parse_reply

try:
    from termios import error as _TermiosError  # a vanished pty or USB adapter (POSIX)
except ImportError:  # pragma: no cover - Windows
    _TermiosError = OSError  # type: ignore[assignment,misc]
_LINK_ERRORS = (serial.SerialException, OSError, _TermiosError)
_VERSION = re.compile(r"NE(\d+)V(\d+)\.(\d+)")


@dataclass(frozen=True, slots=True)
class PumpTiming:
    """Serial settings: the baud rate (the NE-1000's factory default is 19200) and the reply
    timeout [s] of one attempt (each command has two)."""

    baudrate: int = 19200
    reply_timeout: float = 0.5

    def __post_init__(self) -> None:
        if not (math.isfinite(self.reply_timeout) and self.reply_timeout > 0):
            raise ValueError(f"reply_timeout must be > 0 s, not {self.reply_timeout}")


@dataclass(frozen=True, slots=True)
class Identity:
    """What ``VER`` answered: the model number (1000 for an NE-1000) and firmware version."""

    model: int
    firmware: str
    banner: str


class NE1000Pump:
    """One pump at ``address`` (0–99) on ``port`` (a path, or a callable giving one) with a
    syringe of ``diameter_mm`` [mm] inside diameter; see the module docstring."""

    def __init__(
        self,
        port: str | Callable[[], str],
        diameter_mm: float,
        address: int = 0,
        timing: PumpTiming | None = None,
    ) -> None:
        if not 0 <= address <= 99:
            raise ValueError(f"pump address must be 0-99, not {address}")
        if not (math.isfinite(diameter_mm) and 0.1 <= diameter_mm <= 80.0):
            raise ValueError(f"syringe diameter must be 0.1-80 mm, not {diameter_mm}")
        self.address, self.diameter_mm = address, diameter_mm
        self.timing = timing or PumpTiming()
        self._resolve = port if callable(port) else (lambda: port)
        self._port = ""
        self._serial: serial.Serial | None = None
        self._lock = threading.Lock()
        self._rate = 0.0
        self._prompt: Prompt | None = None
        self._fault: str | None = None
        self._closed = False
        try:
            self.identity = self._handshake()
        except PumpFault:
            self._drop_port()
            raise

    # -- Pump ---------------------------------------------------------------------------------

    def set_flow(self, ul_per_min: float) -> None:
        if not math.isfinite(ul_per_min):
            raise PumpFault(f"flow rate must be a finite number of µL/min, not {ul_per_min}")
        if ul_per_min == 0.0:
            self.stop()
            return
        with self._lock:
            number, units = self._rate_text(ul_per_min)
            pumping = self._prompt is not None and self._prompt.pumping
            if pumping and (self._rate == 0.0 or (self._rate > 0) != (ul_per_min > 0)):
                self._command("STP")  # to turn round (or take over a run started by hand)
                pumping = False
            if not pumping:
                self._command("DIR", "INF" if ul_per_min > 0 else "WDR")
            self._command("RAT", number, units)  # a running pump takes a new rate at once
            self._rate = ul_per_min
            if not pumping:
                self._command("RUN")

    def stop(self) -> None:
        with self._lock:
            self._command("STP")
            if self._prompt is Prompt.PAUSED:  # a first STP pauses a program; a second ends it
                self._command("STP")
            self._rate = 0.0

    def status(self) -> PumpStatus:
        with self._lock:
            fault = None
            try:
                self._command("")
            except PumpFault as exc:  # silent: the last known state; an alarm: stopped
                fault = str(exc)
            running = self._prompt is not None and self._prompt.pumping
            return PumpStatus(self._rate if running else 0.0, running, fault is None, fault)

    def close(self) -> None:
        """Stop the pump (best effort) and release the port.  Idempotent."""
        if self._closed:
            return
        with contextlib.suppress(PumpFault):
            self.stop()
        with self._lock:
            self._closed = True  # from now on nothing opens the port again
            self._drop_port()

    # -- extras -------------------------------------------------------------------------------

    @property
    def port(self) -> str:
        return self._port

    @property
    def fault(self) -> str | None:
        """The last command's fault, or None when it was answered."""
        return self._fault

    # -- commands -----------------------------------------------------------------------------

    def _handshake(self) -> Identity:
        with self._lock:
            banner = self._command("VER", ack_reset=True).data
            found = _VERSION.search(banner)
            if found is None:
                raise PumpFault(f"{self._where()}: VER answered {banner!r}, not an NE-series pump")
            self._command("STP", ack_reset=True)
            if self._prompt is Prompt.PAUSED:  # a program was running: end it
                self._command("STP")
            self._command("DIA", format_number(self.diameter_mm))
            self._command("VOL", "0")
            self._rate = 0.0
            return Identity(int(found[1]), f"{found[2]}.{found[3]}", banner)

    def _rate_text(self, ul_per_min: float) -> tuple[str, str]:
        try:
            return format_rate(ul_per_min)
        except ValueError as exc:
            raise PumpFault(f"{self._where()}: {exc}") from None

    def _command(self, command: str, *params: str, ack_reset: bool = False) -> Reply:
        """Send one command and return its reply; PumpFault on silence, an alarm or a refusal.
        ``ack_reset``: a power-up reset alarm is acknowledged by its reply, and the command
        sent again."""
        if self._closed:
            raise PumpFault(f"{self._where()}: the pump driver is closed")
        what = " ".join((command or "status", *params))
        try:
            reply = self._transact(encode(self.address, command, *params), what)
            if reply.alarm == "R" and ack_reset:
                reply = self._transact(encode(self.address, command, *params), what)
        except PumpFault as exc:
            self._fault = str(exc)
            raise
        self._prompt = reply.prompt
        problem = reply.problem
        if problem is not None:
            self._fault = f"{self._where()}: {what}: {problem}"
            if reply.alarm is not None:
                self._prompt, self._rate = Prompt.STOPPED, 0.0  # an alarm stops the pump
            raise PumpFault(self._fault)
        self._fault = None
        return reply

    def _transact(self, data: bytes, what: str) -> Reply:
        for _attempt in range(2):  # once more after silence: the pump may drop a first command
            ser = self._open()
            try:
                ser.reset_input_buffer()
                ser.write(data)
                reply = self._read_reply(ser)
            except _LINK_ERRORS as exc:
                self._drop_port()
                raise PumpFault(f"{self._where()}: serial error on {what}: {exc}") from exc
            if reply is not None:
                return reply
        timeout = 2 * self.timing.reply_timeout
        raise PumpFault(f"no reply from {self._where()} to {what} within {timeout:.2g} s")

    def _read_reply(self, ser: serial.Serial) -> Reply | None:
        """The next reply from our address before the reply timeout, or None."""
        deadline = time.monotonic() + self.timing.reply_timeout
        buffer = b""
        while time.monotonic() < deadline:
            buffer += ser.read(max(1, ser.in_waiting))
            while ETX in buffer:
                frame, buffer = buffer.split(ETX, 1)
                start = frame.rfind(STX)
                if start < 0:
                    continue  # noise before a frame
                try:
                    reply = parse_reply(frame[start + 1 :])
                except WireError:
                    continue
                if reply.address == self.address:
                    return reply
        return None

    def _open(self) -> serial.Serial:
        if self._serial is not None:
            return self._serial
        try:
            self._port = self._resolve()
            self._serial = serial.Serial(
                self._port, self.timing.baudrate, timeout=0.02, write_timeout=0.5, exclusive=True
            )
        except _LINK_ERRORS as exc:
            raise PumpFault(f"cannot open the pump's port {self._port or '?'}: {exc}") from exc
        return self._serial

    def _drop_port(self) -> None:
        ser, self._serial = self._serial, None
        if ser is not None:
            with contextlib.suppress(*_LINK_ERRORS):
                ser.close()

    def _where(self) -> str:
        return f"NE-1000 pump {self.address:02d} on {self._port or '?'}"
