"""Framed binary protocol between the host and the coil firmware (mirrors ``protocol.h``).

Frame: ``0xA5 | version | type | len | payload (len bytes, little-endian) | CRC-16``.
The CRC is CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, not reflected, xorout 0; check
value 0x29B1 for ``b"123456789"``) over version, type, len and payload, sent low byte first.
Host → firmware: SET_FIELD (α [rad], β [rad], f [Hz], B0 [mT], optional uniform Bx/By/Bz
[mT]), ZERO, HEARTBEAT, ESTOP, CLEAR_ESTOP, STATUS? and HELLO (asks for the READY banner on
boards that do not reset when the port opens).  Firmware → host: READY, STATUS, FAULT, ACK.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from enum import IntEnum, IntFlag

START = 0xA5
VERSION = 1
MAX_PAYLOAD = 48
_HEADER = 4
_OVERHEAD = 6


class MsgType(IntEnum):
    SET_FIELD = 0x01
    ZERO = 0x02
    HEARTBEAT = 0x03
    ESTOP = 0x04
    CLEAR_ESTOP = 0x05
    STATUS_REQ = 0x06
    HELLO = 0x07
    READY = 0x81
    STATUS = 0x82
    FAULT = 0x83
    ACK = 0x84


class FaultCode(IntEnum):
    NONE = 0
    CRC = 1
    BAD_FRAME = 2
    WATCHDOG = 3
    ESTOP_LATCHED = 4
    CLAMPED = 5
    ESTOP = 6
    BAD_VALUE = 7


class StatusFlag(IntFlag):
    ACTIVE = 1
    ESTOP = 2
    WATCHDOG = 4
    SENSED = 8


class ProtocolError(ValueError):
    """A payload that does not match its message type."""


_SET_FIELD = struct.Struct("<4fB3f")
_READY = struct.Struct("<BBHH")
_STATUS = struct.Struct("<BB3f3fHI")
_FAULT = struct.Struct("<BB")
_ACK = struct.Struct("<B")
_EMPTY = (
    MsgType.ZERO,
    MsgType.HEARTBEAT,
    MsgType.ESTOP,
    MsgType.CLEAR_ESTOP,
    MsgType.STATUS_REQ,
    MsgType.HELLO,
)


def crc16_ccitt_false(data: bytes, crc: int = 0xFFFF) -> int:
    """CRC-16/CCITT-FALSE of ``data``."""
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else (crc << 1)
            crc &= 0xFFFF
    return crc


@dataclass(frozen=True, slots=True)
class SetField:
    alpha: float
    beta: float
    frequency: float
    amplitude: float
    uniform: tuple[float, float, float] | None = None


@dataclass(frozen=True, slots=True)
class Simple:
    """A command without payload: ZERO, HEARTBEAT, ESTOP, CLEAR_ESTOP, STATUS_REQ, HELLO."""

    type: MsgType


@dataclass(frozen=True, slots=True)
class Ready:
    version: int
    coils: int
    watchdog_ms: int
    tick_hz: int


@dataclass(frozen=True, slots=True)
class Status:
    """Applied field [mT], coil currents [A] (NaN unless sensed), parser CRC errors, uptime."""

    flags: StatusFlag
    last_fault: FaultCode
    field: tuple[float, float, float]
    currents: tuple[float, float, float]
    crc_errors: int
    uptime_ms: int


@dataclass(frozen=True, slots=True)
class Fault:
    code: FaultCode
    info: int


@dataclass(frozen=True, slots=True)
class Ack:
    type: MsgType


Message = SetField | Simple | Ready | Status | Fault | Ack


def encode_frame(msg_type: int, payload: bytes = b"") -> bytes:
    """One frame around ``payload``."""
    if len(payload) > MAX_PAYLOAD:
        raise ProtocolError(f"payload of {len(payload)} bytes exceeds {MAX_PAYLOAD}")
    body = bytes((VERSION, msg_type, len(payload))) + payload
    return bytes((START,)) + body + struct.pack("<H", crc16_ccitt_false(body))


def encode(msg: Message) -> bytes:
    """Serialise a message into one frame."""
    return encode_frame(*_payload(msg))


def _payload(msg: Message) -> tuple[MsgType, bytes]:
    match msg:
        case SetField():
            u = msg.uniform or (0.0, 0.0, 0.0)
            flags = 1 if msg.uniform is not None else 0
            args = (msg.alpha, msg.beta, msg.frequency, msg.amplitude, flags, *u)
            return MsgType.SET_FIELD, _SET_FIELD.pack(*args)
        case Simple():
            return msg.type, b""
        case Ready():
            return MsgType.READY, _READY.pack(msg.version, msg.coils, msg.watchdog_ms, msg.tick_hz)
        case Status():
            return MsgType.STATUS, _STATUS.pack(
                int(msg.flags), int(msg.last_fault), *msg.field, *msg.currents,
                msg.crc_errors, msg.uptime_ms,
            )  # fmt: skip
        case Fault():
            return MsgType.FAULT, _FAULT.pack(int(msg.code), msg.info)
        case Ack():
            return MsgType.ACK, _ACK.pack(int(msg.type))
    raise ProtocolError(f"cannot encode {msg!r}")  # pragma: no cover


def decode(msg_type: int, payload: bytes) -> Message:
    """Parse the payload of one (CRC-checked) frame."""
    try:
        kind = MsgType(msg_type)
        if kind in _EMPTY:
            if payload:
                raise ProtocolError(f"{kind.name} carries no payload")
            return Simple(kind)
        return _decode_payload(kind, payload)
    except (struct.error, ValueError) as exc:
        raise ProtocolError(f"bad frame type 0x{msg_type:02x}: {exc}") from exc


def _decode_payload(kind: MsgType, payload: bytes) -> Message:
    if kind is MsgType.SET_FIELD:
        a, b, f, b0, flags, *u = _SET_FIELD.unpack(payload)
        return SetField(a, b, f, b0, (u[0], u[1], u[2]) if flags & 1 else None)
    if kind is MsgType.READY:
        return Ready(*_READY.unpack(payload))
    if kind is MsgType.STATUS:
        flags, fault, *v, crc, ms = _STATUS.unpack(payload)
        return Status(
            StatusFlag(flags), FaultCode(fault), (v[0], v[1], v[2]), (v[3], v[4], v[5]), crc, ms
        )
    if kind is MsgType.FAULT:
        code, info = _FAULT.unpack(payload)
        return Fault(FaultCode(code), info)
    (acked,) = _ACK.unpack(payload)
    return Ack(MsgType(acked))


class Decoder:
    """Incremental frame decoder: feed raw bytes, get whole messages.

    Garbage before a start byte is skipped; a bad header or CRC drops one byte and re-scans,
    so a corrupted frame never hides the valid frame that follows it.
    """

    def __init__(self) -> None:
        self._buf = bytearray()
        self.crc_errors = 0
        self.garbage_bytes = 0
        self.bad_frames = 0

    def feed(self, data: bytes) -> list[Message]:
        self._buf += data
        out: list[Message] = []
        while (msg := self._next()) is not None:
            if not isinstance(msg, ProtocolError):
                out.append(msg)
        return out

    def _next(self) -> Message | ProtocolError | None:
        buf = self._buf
        while buf:
            start = buf.find(START)
            if start != 0:
                skipped = len(buf) if start < 0 else start
                self.garbage_bytes += skipped
                del buf[:skipped]
                continue
            if len(buf) < _HEADER:
                return None
            length = buf[3]
            if buf[1] != VERSION or length > MAX_PAYLOAD:
                self.bad_frames += 1
                del buf[:1]
                continue
            total = _OVERHEAD + length
            if len(buf) < total:
                return None
            body = bytes(buf[1 : _HEADER + length])
            (crc,) = struct.unpack_from("<H", buf, _HEADER + length)
            if crc != crc16_ccitt_false(body):
                self.crc_errors += 1
                del buf[:1]
                continue
            del buf[:total]
            try:
                return decode(body[1], body[3:])
            except ProtocolError as exc:
                self.bad_frames += 1
                return exc
        return None


def describe_fault(fault: Fault) -> str:
    """One operator-readable line for a firmware FAULT."""
    text = {
        FaultCode.WATCHDOG: "firmware watchdog fired: no valid packet for the watchdog period",
        FaultCode.CRC: "CRC errors on the serial link",
        FaultCode.CLAMPED: "firmware clamped a command (host limits above firmware limits?)",
        FaultCode.ESTOP: "hardware E-stop pressed",
        FaultCode.ESTOP_LATCHED: "command refused: E-stop latched (send CLEAR_ESTOP)",
        FaultCode.BAD_VALUE: "command refused: non-finite value",
        FaultCode.BAD_FRAME: "firmware rejected a malformed frame",
    }
    return text.get(fault.code, f"fault {fault.code.name}") + f" (info {fault.info})"
