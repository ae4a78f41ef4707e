"""Framed protocol: round trips, CRC-16/CCITT-FALSE, garbage and CRC-error resilience."""

from __future__ import annotations

import math
import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hardware.coils.wire import (
    MAX_PAYLOAD,
    START,
    Ack,
    Decoder,
    Fault,
    FaultCode,
    Message,
    MsgType,
    ProtocolError,
    Ready,
    SetField,
    Simple,
    Status,
    StatusFlag,
    crc16_ccitt_false,
    decode,
    encode,
    encode_frame,
)

f32 = st.floats(width=32, allow_nan=False)
vec3 = st.tuples(f32, f32, f32)
u8 = st.integers(0, 255)
messages = st.one_of(
    st.builds(SetField, f32, f32, f32, f32, vec3 | st.none()),
    st.builds(
        Simple,
        st.sampled_from(
            [
                MsgType.ZERO,
                MsgType.HEARTBEAT,
                MsgType.ESTOP,
                MsgType.CLEAR_ESTOP,
                MsgType.STATUS_REQ,
                MsgType.HELLO,
            ]
        ),
    ),  # fmt: skip
    st.builds(Ready, u8, u8, st.integers(0, 65535), st.integers(0, 65535)),
    st.builds(
        Status,
        st.integers(0, 15).map(StatusFlag),
        st.sampled_from(FaultCode),
        vec3,
        vec3,
        st.integers(0, 65535),
        st.integers(0, 2**32 - 1),
    ),
    st.builds(Fault, st.sampled_from(FaultCode), u8),
    st.builds(Ack, st.sampled_from(MsgType)),
)


def test_crc_is_ccitt_false() -> None:
    assert crc16_ccitt_false(b"123456789") == 0x29B1
    assert crc16_ccitt_false(b"") == 0xFFFF


def test_frame_layout_is_little_endian() -> None:
    frame = encode(SetField(1.0, 2.0, 3.0, 4.0, (5.0, 6.0, 7.0)))
    assert frame[:4] == bytes((START, 1, MsgType.SET_FIELD, 29))
    assert struct.unpack_from("<4fB3f", frame, 4) == (1.0, 2.0, 3.0, 4.0, 1, 5.0, 6.0, 7.0)
    assert struct.unpack_from("<H", frame, 33)[0] == crc16_ccitt_false(frame[1:33])
    assert len(encode(Simple(MsgType.HEARTBEAT))) == 6


@settings(max_examples=150, deadline=None)
@given(msg=messages)
def test_every_message_round_trips(msg: Message) -> None:
    (back,) = Decoder().feed(encode(msg))
    assert back == msg


@settings(max_examples=100, deadline=None)
@given(
    msgs=st.lists(messages, min_size=1, max_size=6),
    garbage=st.lists(st.binary(max_size=40), min_size=7, max_size=7),
    cuts=st.lists(st.integers(1, 16), max_size=30),
)
def test_garbage_between_frames_and_arbitrary_chunking(
    msgs: list[Message], garbage: list[bytes], cuts: list[int]
) -> None:
    stream = garbage[0] + b"".join(encode(m) + g for m, g in zip(msgs, garbage[1:], strict=False))
    decoder, out, i = Decoder(), [], 0
    for cut in cuts:
        out += decoder.feed(stream[i : i + cut])
        i += cut
    out += decoder.feed(stream[i:])
    # Garbage may by chance contain a valid frame; every real frame still arrives, in order.
    it = iter(out)
    assert all(any(m == o for o in it) for m in msgs)


@settings(max_examples=100, deadline=None)
@given(msg=messages, data=st.data())
def test_corrupted_frames_are_rejected_and_the_next_frame_survives(
    msg: Message, data: st.DataObject
) -> None:
    frame = bytearray(encode(msg))
    pos = data.draw(st.integers(1, len(frame) - 1), label="pos")
    bit = data.draw(st.integers(0, 7), label="bit")
    frame[pos] ^= 1 << bit
    decoder = Decoder()
    beat = Simple(MsgType.HEARTBEAT)
    # A corrupted length byte can swallow up to MAX_PAYLOAD following bytes before the CRC
    # fails; a live link keeps sending heartbeats, so the stream resynchronises.
    out = decoder.feed(bytes(frame) + encode(beat) * 10)
    assert msg not in out or msg == beat
    assert out and out[-1] == beat and out.count(beat) >= 10 - (MAX_PAYLOAD + 6) // 6
    assert decoder.crc_errors + decoder.bad_frames + decoder.garbage_bytes > 0


def test_counts_crc_errors() -> None:
    frame = bytearray(encode(Simple(MsgType.ZERO)))
    frame[-1] ^= 0xFF
    decoder = Decoder()
    assert decoder.feed(bytes(frame)) == []
    assert decoder.crc_errors == 1


def test_valid_crc_with_bad_payload_is_dropped_not_raised() -> None:
    decoder = Decoder()
    junk = encode_frame(0x42, b"\x01") + encode_frame(MsgType.SET_FIELD, b"\x00" * 3)
    assert decoder.feed(junk + encode(Simple(MsgType.ZERO))) == [Simple(MsgType.ZERO)]
    assert decoder.bad_frames == 2
    with pytest.raises(ProtocolError):
        decode(MsgType.HEARTBEAT, b"\x00")


def test_oversized_payload_is_refused() -> None:
    with pytest.raises(ProtocolError):
        encode_frame(MsgType.STATUS, bytes(MAX_PAYLOAD + 1))


def test_nan_survives_the_wire_for_unsensed_currents() -> None:
    status = Status(StatusFlag.ACTIVE, FaultCode.NONE, (1.0, 0.0, 0.0), (math.nan,) * 3, 0, 5)
    (back,) = Decoder().feed(encode(status))
    assert isinstance(back, Status) and all(math.isnan(c) for c in back.currents)
