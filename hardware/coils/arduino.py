"""``ArduinoCoils``: the :class:`CoilDriver` for the Arduino Mega 2560 coil controller.

The host sends rotation *parameters* (Algorithm 2, eq:B_original) in framed packets
(:mod:`hardware.coils.wire`); the firmware synthesises B(t) at ≥ 1 kHz and zeroes the coils when
no valid packet arrives for 200 ms.  One I/O thread reads replies, sends HEARTBEAT at ≥ 10 Hz
and reconnects with exponential backoff.  Every value is clamped on the host first
(:func:`hardware.magnetics.helmholtz.clamp_command`); every fault becomes a :class:`CoilEvent`.
"""

from __future__ import annotations

import atexit
import contextlib
import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import serial

from hardware.coils.events import CoilEventListener, EventHub, EventKind
from hardware.coils.ports import port_resolver
from hardware.coils.wire import (
    VERSION,
    Ack,
    Decoder,
    Fault,
    FaultCode,
    Message,
    MsgType,
    Ready,
    SetField,
    Simple,
    Status,
    describe_fault,
    encode,
)
from hardware.magnetics.helmholtz import HelmholtzRig, clamp_command
from hardware.protocols import DeviceFault, FieldCommand

_REFUSALS = frozenset({FaultCode.ESTOP_LATCHED, FaultCode.BAD_VALUE, FaultCode.BAD_FRAME})
_LINK_ERRORS = (serial.SerialException, OSError)


@dataclass(frozen=True, slots=True)
class LinkTiming:
    """Serial link timing [s] unless noted; tests shorten the waits."""

    baudrate: int = 115200
    boot_wait: float = 2.0  # passive wait for READY after the DTR reset (Mega bootloader)
    handshake_timeout: float = 3.0  # then HELLO probes for this long
    hello_interval: float = 0.25
    heartbeat_hz: float = 20.0  # [Hz], ≥ 10 so a 200 ms firmware watchdog never starves
    reply_timeout: float = 0.25
    backoff_initial: float = 0.25
    backoff_max: float = 5.0

    def __post_init__(self) -> None:
        if self.heartbeat_hz < 10.0:
            raise ValueError(f"heartbeat_hz must be ≥ 10 Hz, got {self.heartbeat_hz}")


class ArduinoCoils:
    """Helmholtz coils behind the firmware in ``hardware/firmware`` (implements CoilDriver).

    ``port`` is a path, ``"auto"`` (USB discovery on every reconnect) or a callable returning
    a path.  The constructor returns once the READY handshake succeeded (else DeviceFault).
    ``subscribe(listener)`` delivers every :class:`~hardware.coils.events.CoilEvent`; while
    the link is down ``apply``/``zero`` raise DeviceFault and the I/O thread reconnects.
    """

    def __init__(
        self,
        port: str | Callable[[], str] = "auto",
        rig: HelmholtzRig | None = None,
        timing: LinkTiming | None = None,
        connect_timeout: float | None = None,
    ) -> None:
        self.rig = rig or HelmholtzRig()
        self.timing = timing or LinkTiming()
        self.events = EventHub()
        self.heartbeats_sent = 0
        self._hellos_pending = 0  # READY replies still due to HELLO probes (not restarts)
        self._resolve = port_resolver(port)
        self._serial: serial.Serial | None = None
        self._ready: Ready | None = None
        self._port = ""
        self._decoder = Decoder()
        self._replies: queue.Queue[Message | None] = queue.Queue()
        self._write_lock = threading.Lock()
        self._cmd_lock = threading.Lock()
        self._connected = threading.Event()
        self._closing = threading.Event()
        self._closed = False
        self._hb_suspended_until = 0.0
        self._thread = threading.Thread(target=self._run, name="arduino-coils", daemon=True)
        atexit.register(self.close)
        self._thread.start()
        wait = connect_timeout
        if wait is None:
            wait = self.timing.boot_wait + self.timing.handshake_timeout + 0.5
        if not self._connected.wait(wait):
            self.close()
            raise DeviceFault(f"coil controller did not answer within {wait:.1f} s")

    # -- CoilDriver --------------------------------------------------------------------------

    def apply(self, command: FieldCommand) -> None:
        """Clamp, map to coil channels and send; raises DeviceFault if the board refuses."""
        result = clamp_command(command, self.rig)
        if result.clamped:
            self.events.emit(EventKind.CLAMPED, "; ".join(result.reasons))
        cmd = result.command
        if cmd.is_off:
            self.zero()
            return
        ch = self.rig.to_channels(cmd)
        msg = SetField(ch.alpha, ch.beta, ch.frequency, ch.amplitude, ch.uniform)
        self._transact(msg, MsgType.SET_FIELD)

    def zero(self) -> None:
        """All coils to 0 A now; DeviceFault if the board cannot be reached."""
        self._transact(Simple(MsgType.ZERO), MsgType.ZERO)

    def close(self) -> None:
        """Zero (best effort), stop the I/O thread and release the port.  Idempotent."""
        if self._closed:
            return
        self._closed = True
        atexit.unregister(self.close)
        if self._connected.is_set():
            try:
                self._transact(Simple(MsgType.ZERO), MsgType.ZERO, check_open=False)
                self.events.emit(EventKind.ZEROED, "coils zeroed on close")
            except DeviceFault as exc:
                self.events.emit(EventKind.ZERO_FAILED, f"zero on close failed: {exc}")
        self._closing.set()
        if self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)
        self._drop_port()

    # -- extras ------------------------------------------------------------------------------

    @property
    def connected(self) -> bool:
        return self._connected.is_set()

    @property
    def ready(self) -> Ready | None:
        """The firmware's READY banner of the current connection."""
        return self._ready

    @property
    def port(self) -> str:
        return self._port

    def subscribe(self, listener: CoilEventListener) -> Callable[[], None]:
        return self.events.subscribe(listener)

    def wait_connected(self, timeout: float) -> bool:
        return self._connected.wait(timeout)

    def status(self) -> Status:
        reply = self._transact(Simple(MsgType.STATUS_REQ), MsgType.STATUS_REQ)
        assert isinstance(reply, Status)
        return reply

    def estop(self) -> None:
        """Latch the firmware E-stop (coils to zero until :meth:`clear_estop`)."""
        self._transact(Simple(MsgType.ESTOP), MsgType.ESTOP)
        self.events.emit(EventKind.ESTOP, "E-stop latched by the host", FaultCode.ESTOP)

    def clear_estop(self) -> None:
        self._transact(Simple(MsgType.CLEAR_ESTOP), MsgType.CLEAR_ESTOP)

    def suspend_heartbeat(self, seconds: float) -> None:
        """Stop heartbeats for ``seconds`` (proves the firmware watchdog; used by tests)."""
        self._hb_suspended_until = time.monotonic() + seconds

    # -- commands ----------------------------------------------------------------------------

    def _transact(self, msg: Message, kind: MsgType, check_open: bool = True) -> Message:
        if check_open and self._closed:
            raise DeviceFault("coil driver is closed")
        try:
            with self._cmd_lock:
                for _attempt in range(2):  # one retry: a frame may be lost to a CRC error
                    self._drain_replies()
                    self._write(encode(msg))
                    reply = self._await_reply(kind)
                    if reply is not None:
                        return reply
            where = self._port or "the coil controller"
            raise DeviceFault(f"no reply to {kind.name} from {where}")
        except DeviceFault as exc:
            self.events.emit(EventKind.COMMAND_FAILED, f"{kind.name}: {exc}")
            raise

    def _await_reply(self, kind: MsgType) -> Message | None:
        deadline = time.monotonic() + self.timing.reply_timeout
        while (left := deadline - time.monotonic()) > 0:
            try:
                reply = self._replies.get(timeout=left)
            except queue.Empty:
                return None
            if reply is None:
                raise DeviceFault(f"link lost while waiting for {kind.name}")
            if isinstance(reply, Fault) and reply.info == kind and reply.code in _REFUSALS:
                raise DeviceFault(f"{kind.name}: {describe_fault(reply)}")
            if _answers(reply, kind):
                return reply
        return None

    def _drain_replies(self) -> None:
        with contextlib.suppress(queue.Empty):
            while True:
                self._replies.get_nowait()

    def _write(self, data: bytes) -> None:
        with self._write_lock:
            ser = self._serial
            if ser is None or not self._connected.is_set():
                raise DeviceFault("coil controller not connected")
            try:
                ser.write(data)
            except _LINK_ERRORS as exc:
                raise DeviceFault(f"write to {self._port} failed: {exc}") from exc

    # -- I/O thread --------------------------------------------------------------------------

    def _run(self) -> None:
        backoff = self.timing.backoff_initial
        reported = False
        while not self._closing.is_set():
            try:
                self._open_and_handshake()
            except (DeviceFault, *_LINK_ERRORS) as exc:
                self._drop_port()
                if not reported:
                    self.events.emit(EventKind.CONNECT_FAILED, f"{exc}; retrying with backoff")
                    reported = True
                self._closing.wait(backoff)
                backoff = min(2 * backoff, self.timing.backoff_max)
                continue
            backoff, reported = self.timing.backoff_initial, False
            assert self._ready is not None
            self.events.emit(
                EventKind.CONNECTED,
                f"{self._port}: protocol v{self._ready.version}, {self._ready.coils} coils, "
                f"watchdog {self._ready.watchdog_ms} ms, synthesis {self._ready.tick_hz} Hz",
            )
            try:
                self._pump()
            except _LINK_ERRORS as exc:
                self._on_link_lost(exc)

    def _open_and_handshake(self) -> None:
        self._port = self._resolve()
        self._hellos_pending = 0
        ser = serial.Serial(
            self._port, self.timing.baudrate, timeout=0.01, write_timeout=0.5, exclusive=True
        )
        self._serial, self._decoder = ser, Decoder()  # opening pulses DTR: the Mega resets
        t = self.timing
        start = time.monotonic()
        next_hello = start + t.boot_wait
        while (now := time.monotonic()) < start + t.boot_wait + t.handshake_timeout:
            if self._closing.is_set():
                raise DeviceFault("closing")
            for msg in self._decoder.feed(ser.read(256)):
                if isinstance(msg, Ready):
                    self._hellos_pending = max(0, self._hellos_pending - 1)
                    return self._accept(ser, msg)
            if now >= next_hello:
                ser.write(encode(Simple(MsgType.HELLO)))
                self._hellos_pending += 1
                next_hello = now + t.hello_interval
        raise DeviceFault(f"no READY banner from {self._port}")

    def _accept(self, ser: serial.Serial, ready: Ready) -> None:
        if ready.version != VERSION or ready.coils != 3:
            raise DeviceFault(
                f"firmware speaks protocol v{ready.version} with {ready.coils} coils; "
                f"this host needs v{VERSION} with 3"
            )
        ser.write(encode(Simple(MsgType.ZERO)))  # never resume an old field after a reconnect
        self._ready = ready
        self._connected.set()

    def _pump(self) -> None:
        ser = self._serial
        assert ser is not None
        period = 1.0 / self.timing.heartbeat_hz
        next_beat = time.monotonic()
        while not self._closing.is_set():
            for msg in self._decoder.feed(ser.read(max(1, ser.in_waiting))):
                self._handle(msg)
            now = time.monotonic()
            if now >= next_beat:
                next_beat = now + period
                if now >= self._hb_suspended_until:
                    with self._write_lock:
                        ser.write(encode(Simple(MsgType.HEARTBEAT)))
                    self.heartbeats_sent += 1

    def _handle(self, msg: Message) -> None:
        if isinstance(msg, Fault):
            self.events.emit(EventKind.FIRMWARE_FAULT, describe_fault(msg), msg.code)
            if msg.code in _REFUSALS:
                self._replies.put(msg)
        elif isinstance(msg, Ready):
            self._ready = msg
            if self._hellos_pending > 0:  # a late answer to a handshake probe
                self._hellos_pending -= 1
            else:  # the board reset behind our back: it is at zero now
                self.events.emit(EventKind.FIRMWARE_FAULT, "controller restarted (READY)")
        elif isinstance(msg, Ack | Status):
            self._replies.put(msg)

    def _on_link_lost(self, exc: BaseException) -> None:
        self._connected.clear()
        self.events.emit(EventKind.DISCONNECTED, f"{self._port}: {exc}")
        try:
            ser = self._serial
            assert ser is not None
            ser.write(encode(Simple(MsgType.ZERO)))
            ser.flush()
            self.events.emit(EventKind.ZEROED, "ZERO sent after the link error")
        except (AssertionError, *_LINK_ERRORS) as err:
            self.events.emit(
                EventKind.ZERO_FAILED,
                f"could not send ZERO ({err}); the firmware watchdog zeroes the coils",
            )
        self._replies.put(None)
        self._drop_port()

    def _drop_port(self) -> None:
        with self._write_lock:
            ser, self._serial = self._serial, None
        self._connected.clear()
        if ser is not None:
            with contextlib.suppress(*_LINK_ERRORS):
                ser.close()


def _answers(reply: Message, kind: MsgType) -> bool:
    if kind is MsgType.STATUS_REQ:
        return isinstance(reply, Status)
    return isinstance(reply, Ack) and reply.type == kind
