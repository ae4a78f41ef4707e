"""Live fan-out to WebSocket clients (cf. foxglove ws-protocol's threaded server).

* The worker thread hands a finished frame to :class:`FrameEncoder` (a latest-wins slot) and
  returns at once.  The encoder thread downscales to ≤ ``max_width`` px (``INTER_LINEAR``;
  ``INTER_AREA`` costs 10–19 ms), JPEG-encodes **once per frame**, hands the same JPEG to the
  run's frame archive and the downscaled image to its video recorder (:class:`RunSinks`), and
  passes the bytes to asyncio only through ``loop.call_soon_threadsafe``.
* :class:`Broadcaster` keeps one :class:`ClientMailbox` per client: the latest frame (older
  ones are dropped and counted) plus a bounded queue of JSON texts.  Each client has its own
  sender task with a send timeout, so a stalled client loses frames (and is closed after the
  timeout) without slowing the loop or any other client.

Binary frame layout (little-endian): ``opcode u8 (=1) | seq u32 | t_capture f64 | t_sent f64``
followed by the JPEG; both times are Unix epoch seconds, so ``t_sent − t_capture`` is the
server-side frame age and ``now − t_capture`` the end-to-end latency.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import struct
import threading
import time
from collections import deque
from collections.abc import Awaitable, Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel

from backend.loop.contract import AnnotatedImage, drawn

log = logging.getLogger(__name__)

OP_FRAME = 0x01
FRAME_HEADER = struct.Struct("<BIdd")
TEXT_QUEUE = 1024


class WsSink(Protocol):
    """What the broadcaster needs from a WebSocket connection."""

    async def send_text(self, data: str) -> None: ...

    async def send_bytes(self, data: bytes) -> None: ...


@dataclass(frozen=True, slots=True)
class EncodedFrame:
    """One JPEG frame ready for every client; ``t_capture`` is Unix epoch [s]."""

    seq: int
    t_capture: float
    jpeg: bytes

    def packet(self, t_sent: float) -> bytes:
        return (
            FRAME_HEADER.pack(OP_FRAME, self.seq & 0xFFFFFFFF, self.t_capture, t_sent) + self.jpeg
        )


def downscale(image: NDArray[np.uint8], max_width: int) -> NDArray[np.uint8]:
    """Shrink to at most ``max_width`` px wide, keeping the aspect ratio (INTER_LINEAR)."""
    import cv2

    height, width = image.shape[:2]
    if width <= max_width:
        return image
    size = (max_width, max(1, round(height * max_width / width)))
    return np.asarray(cv2.resize(image, size, interpolation=cv2.INTER_LINEAR), dtype=np.uint8)


def encode_jpeg(image: NDArray[np.uint8], quality: int) -> bytes:
    import cv2

    ok, buf = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise ValueError("JPEG encoding failed")
    return bytes(buf)


class ClientMailbox:
    """One client: the latest frame, a bounded text queue and a sender task."""

    def __init__(self, sink: WsSink, send_timeout: float) -> None:
        self.sink = sink
        self.send_timeout = send_timeout
        self.frame: EncodedFrame | None = None
        self.texts: deque[str] = deque(maxlen=TEXT_QUEUE)
        self.frames_sent = 0
        self.frames_dropped = 0
        self.texts_dropped = 0
        self._wake = asyncio.Event()

    def put_frame(self, frame: EncodedFrame) -> None:
        if self.frame is not None:
            self.frames_dropped += 1
        self.frame = frame
        self._wake.set()

    def put_text(self, text: str) -> None:
        if len(self.texts) == self.texts.maxlen:
            self.texts_dropped += 1
        self.texts.append(text)
        self._wake.set()

    async def run(self) -> None:
        """Send until the connection fails or a send exceeds the timeout (then raise)."""
        while True:
            await self._wake.wait()
            self._wake.clear()
            while self.texts:
                await self._send(self.sink.send_text(self.texts.popleft()))
            frame, self.frame = self.frame, None
            if frame is not None:
                await self._send(self.sink.send_bytes(frame.packet(time.time())))
                self.frames_sent += 1

    async def _send(self, op: Awaitable[None]) -> None:
        await asyncio.wait_for(op, self.send_timeout)


class Broadcaster:
    """Fan-out on the asyncio loop; ``*_threadsafe`` methods may be called from any thread."""

    def __init__(self, loop: asyncio.AbstractEventLoop, send_timeout: float = 5.0) -> None:
        self.loop = loop
        self.send_timeout = send_timeout
        self.clients: set[ClientMailbox] = set()
        self.connections = 0  # admitted, from before the handshake to the end

    def admit(self, cap: int) -> bool:
        """Count one more connection unless ``cap`` are open (call :meth:`leave` after)."""
        if self.connections >= cap:
            return False
        self.connections += 1
        return True

    def leave(self) -> None:
        self.connections -= 1

    def _call(self, fn: Callable[..., None], *args: Any) -> None:
        with contextlib.suppress(RuntimeError):  # loop already closed at shutdown
            self.loop.call_soon_threadsafe(fn, *args)

    def publish_frame_threadsafe(self, frame: EncodedFrame) -> None:
        self._call(self._fan_frame, frame)

    def publish_threadsafe(self, message: BaseModel) -> None:
        """Serialise once (in the caller's thread) and queue the text for every client."""
        self._call(self._fan_text, message.model_dump_json())

    def _fan_frame(self, frame: EncodedFrame) -> None:
        for client in self.clients:
            client.put_frame(frame)

    def _fan_text(self, text: str) -> None:
        for client in self.clients:
            client.put_text(text)

    def register(self, sink: WsSink, first: list[str] | None = None) -> ClientMailbox:
        """Add a client whose mailbox starts with ``first`` (e.g. serverInfo)."""
        client = ClientMailbox(sink, self.send_timeout)
        for text in first or []:
            client.put_text(text)
        self.clients.add(client)
        return client

    async def serve(self, client: ClientMailbox) -> None:
        """Run the client's sender until it fails or times out, then unregister it."""
        try:
            await client.run()
        finally:
            self.clients.discard(client)


class FrameSink(Protocol):
    """The video recorder: takes the downscaled BGR frame."""

    def submit(self, image: NDArray[np.uint8], seq: int) -> None: ...


class JpegSink(Protocol):
    """The frame archive: takes the stream's JPEG as encoded (never encodes again)."""

    def submit(self, seq: int, t_capture: float, jpeg: bytes, width: int, height: int) -> None: ...


@dataclass(frozen=True, slots=True)
class RunSinks:
    """Where a run's frames go besides the stream; captured with each frame at submit time."""

    video: FrameSink | None = None
    archive: JpegSink | None = None
    clip: FrameSink | None = None  # a recording on demand (backend.service.media)


class FrameEncoder:
    """Encoder thread: latest-wins slot → downscale → JPEG → broadcaster (+ run sinks)."""

    def __init__(
        self, publish: Callable[[EncodedFrame], None], max_width: int = 1024, quality: int = 80
    ) -> None:
        self._publish = publish
        self.max_width = max_width
        self.quality = quality
        self.sinks = RunSinks()
        self.encoded = 0
        self.dropped = 0
        self._slot: tuple[AnnotatedImage, int, float, RunSinks] | None = None
        self._cond = threading.Condition()
        self._closed = False
        self._thread = threading.Thread(target=self._work, name="frame-encoder", daemon=True)
        self._thread.start()

    def submit(self, image: AnnotatedImage, seq: int, t_capture_wall: float) -> None:
        """Hand over one annotated frame, or the function that draws it (called here, on the
        encoder thread); never blocks beyond a lock (drops the older one)."""
        with self._cond:
            if self._slot is not None:
                self.dropped += 1
            self._slot = (image, seq, t_capture_wall, self.sinks)
            self._cond.notify()

    def close(self) -> None:
        with self._cond:
            self._closed = True
            self._cond.notify()
        self._thread.join(timeout=5)

    def _work(self) -> None:
        while True:
            with self._cond:
                while self._slot is None and not self._closed:
                    self._cond.wait()
                if self._closed:
                    return
                assert self._slot is not None
                (image, seq, t_capture, sinks), self._slot = self._slot, None
            try:
                small = downscale(drawn(image), self.max_width)
                jpeg = encode_jpeg(small, self.quality)
                self._publish(EncodedFrame(seq, t_capture, jpeg))
                if sinks.archive is not None:
                    height, width = small.shape[:2]
                    sinks.archive.submit(seq, t_capture, jpeg, width, height)
                if sinks.video is not None:
                    sinks.video.submit(small, seq)
                if sinks.clip is not None:
                    sinks.clip.submit(small, seq)
                self.encoded += 1
            except Exception:  # one bad frame must not stop the stream
                log.exception("frame %d not encoded", seq)
