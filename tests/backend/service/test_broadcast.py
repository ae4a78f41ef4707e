"""Fan-out: one encode per frame, ≤ 1024 px wide, latest-frame mailboxes, stalled clients."""

from __future__ import annotations

import asyncio
import functools
import threading
import time

import cv2
import numpy as np

from backend.service.broadcast import (
    FRAME_HEADER,
    OP_FRAME,
    Broadcaster,
    EncodedFrame,
    FrameEncoder,
    downscale,
)
from backend.service.protocol import Pong
from tests.backend.support import wait_until


class Sink:
    """A WebSocket stand-in; ``stall`` makes every send hang forever."""

    def __init__(self, stall: bool = False) -> None:
        self.stall = stall
        self.frames: list[bytes] = []
        self.texts: list[str] = []

    async def send_text(self, data: str) -> None:
        if self.stall:
            await asyncio.Event().wait()
        self.texts.append(data)

    async def send_bytes(self, data: bytes) -> None:
        if self.stall:
            await asyncio.Event().wait()
        await asyncio.sleep(0)
        self.frames.append(data)


def test_downscale_keeps_aspect_and_width_limit() -> None:
    image = np.zeros((2048, 2448, 3), np.uint8)
    assert downscale(image, 1024).shape == (857, 1024, 3)
    small = np.zeros((100, 200, 3), np.uint8)
    assert downscale(small, 1024) is small


def test_packet_header_layout() -> None:
    packet = EncodedFrame(7, 1000.25, b"\xff\xd8jpeg").packet(1000.5)
    assert FRAME_HEADER.size == 21
    assert FRAME_HEADER.unpack(packet[:21]) == (OP_FRAME, 7, 1000.25, 1000.5)
    assert packet[21:] == b"\xff\xd8jpeg"


def test_encoder_encodes_once_and_latest_wins() -> None:
    got: list[EncodedFrame] = []
    done = threading.Event()

    def publish(frame: EncodedFrame) -> None:
        got.append(frame)
        done.set()

    enc = FrameEncoder(publish, max_width=1024, quality=70)
    image = np.random.default_rng(0).integers(0, 255, (600, 2000, 3), dtype=np.uint8)
    enc.submit(image, 1, 10.0)
    assert done.wait(5)
    decoded = cv2.imdecode(np.frombuffer(got[0].jpeg, np.uint8), cv2.IMREAD_COLOR)
    assert decoded is not None and decoded.shape == (307, 1024, 3)
    for seq in range(2, 40):
        enc.submit(image, seq, 10.0)
    wait_until(lambda: got[-1].seq == 39, what="the latest frame encoded")
    enc.close()
    assert enc.encoded == len(got) and got[-1].seq == 39
    assert enc.encoded + enc.dropped == 39


def test_encoder_draws_lazy_frames_on_its_own_thread_and_skips_dropped_ones() -> None:
    # the pipeline hands over a drawing function: the loop thread never pays for drawing,
    # and frames the encoder drops (latest wins) are never drawn at all
    drawn: list[tuple[int, str]] = []
    done = threading.Event()
    enc = FrameEncoder(lambda frame: done.set() if frame.seq == 20 else None, max_width=256)
    release = threading.Event()

    def draw(seq: int) -> np.ndarray:
        drawn.append((seq, threading.current_thread().name))
        release.wait(5)  # hold the encoder on the first frame while more arrive
        return np.zeros((100, 200, 3), np.uint8)

    for seq in range(1, 21):
        enc.submit(functools.partial(draw, seq), seq, 0.0)
    release.set()
    assert done.wait(5)
    enc.close()
    assert {name for _, name in drawn} == {"frame-encoder"}
    assert len(drawn) == enc.encoded < 20 and drawn[-1][0] == 20


def test_stalled_client_neither_slows_nor_starves_others() -> None:
    async def scenario() -> tuple[list[Sink], Sink, int, float]:
        bc = Broadcaster(asyncio.get_running_loop(), send_timeout=0.5)
        fast = [Sink() for _ in range(3)]
        stalled = Sink(stall=True)
        mailboxes = [bc.register(s, ["hello"]) for s in [*fast, stalled]]
        tasks = [asyncio.create_task(bc.serve(m)) for m in mailboxes]
        n, worst = 100, 0.0

        def producer() -> None:
            nonlocal worst
            for seq in range(n):
                t0 = time.perf_counter()
                bc.publish_frame_threadsafe(EncodedFrame(seq, 0.0, b"x" * 20000))
                bc.publish_threadsafe(Pong(op="pong", t=float(seq)))
                worst = max(worst, time.perf_counter() - t0)
                time.sleep(0.01)

        await asyncio.to_thread(producer)
        await asyncio.wait([tasks[-1]], timeout=10)  # its send timeout is 0.5 s
        assert tasks[-1].done(), "stalled client was not dropped after the send timeout"
        assert mailboxes[-1] not in bc.clients
        for t in tasks[:-1]:
            t.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
        return fast, stalled, n, worst

    fast, stalled, n, worst = asyncio.run(scenario())
    for sink in fast:
        assert len(sink.frames) >= 0.9 * n
        assert len(sink.texts) == n + 1
    assert stalled.frames == []
    assert worst < 0.25  # publishing never waits for any client (a wait is a 0.5 s send timeout)
