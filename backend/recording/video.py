"""Per-run video segments (H.264 through PyAV by default), each mapped to the frame sequence
numbers it holds.

Writing happens on the recorder's own thread behind a small bounded queue, so a slow disk
drops video frames (counted in ``dropped``) and never delays the control loop.  A segment is
closed every ``segment_frames`` frames, and its ``first_seq..last_seq`` range is stored so a
replay can find the video frame for any telemetry row.

Every segment is recorded with a state: ``recording`` while it is written, ``finalised`` once
its writer is released (only then is the file playable: an mp4 gets its index at the end),
``unreadable`` when releasing it failed.  A segment a killed process left ``recording`` is
marked ``unreadable`` when the store opens again.  The directory is created on the
recorder's thread at the first frame; failures go to ``on_fault``, once per change.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from backend.recording.drain import Drain

log = logging.getLogger(__name__)

#: codec → (how it is written, file suffix): H.264 through PyAV's libx264 (what browsers play,
#: ~10 ms per 1024² frame at its ultrafast preset); MPEG-4 part 2 and VP8 through OpenCV
#: (browsers do not play mp4v; VP8 costs ~150 ms per 1024² frame, too slow for 25 fps).
CODECS: dict[str, tuple[str, str]] = {
    "h264": ("libx264", ".mp4"),
    "mp4v": ("mp4v", ".mp4"),
    "vp80": ("VP80", ".webm"),
}
H264_OPTIONS = {"preset": "ultrafast", "tune": "zerolatency", "crf": "26"}


class H264Writer:
    """One H.264 MP4 file through PyAV (libx264, yuv420p, index at the front on close, so a
    browser starts playing before it has the whole file).  Frames are BGR uint8 of the size
    given; an odd width or height loses its last column or row (yuv420p needs even ones)."""

    def __init__(self, path: Path, fps: float, width: int, height: int) -> None:
        import av

        self._w, self._h = width - width % 2, height - height % 2
        self._out = av.open(str(path), "w", options={"movflags": "+faststart"})
        try:
            stream = self._out.add_stream("libx264", rate=round(fps), options=H264_OPTIONS)
            stream.width, stream.height, stream.pix_fmt = self._w, self._h, "yuv420p"
        except Exception:
            self._out.close()
            raise
        self._stream = stream
        self._av = av

    def write(self, image: NDArray[np.uint8]) -> None:
        frame = self._av.VideoFrame.from_ndarray(
            np.ascontiguousarray(image[: self._h, : self._w]), format="bgr24"
        )
        for packet in self._stream.encode(frame):
            self._out.mux(packet)

    def release(self) -> None:
        try:
            for packet in self._stream.encode():  # flush the encoder's delayed frames
                self._out.mux(packet)
        finally:
            self._out.close()


SegmentSink = Callable[[int, str, dict[str, Any], str], None]  # (idx, path, meta, state)
FaultSink = Callable[[str | None], None]  # a failure's reason, or None when writes work again


@dataclass(slots=True)
class _Segment:
    idx: int
    path: Path
    writer: Any  # cv2.VideoWriter
    width: int
    height: int
    first_seq: int
    last_seq: int
    n_frames: int = 0


def open_writer(codec: str, path: Path, fps: float, width: int, height: int) -> Any:
    """A writer of ``codec`` (:data:`CODECS`) with ``write(bgr_image)`` and ``release()``."""
    fourcc, _ = CODECS[codec]
    if fourcc == "libx264":
        return H264Writer(path, fps, width, height)
    import cv2

    writer = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*fourcc), fps, (width, height))
    if not writer.isOpened():
        raise OSError(f"cannot open video writer {path}")
    return writer


class VideoRecorder:
    """Records one run into ``directory/seg_00000.mp4`` … on a background thread."""

    def __init__(
        self,
        directory: Path,
        on_segment: SegmentSink,
        fps: float = 25.0,
        segment_frames: int = 1500,
        codec: str = "h264",
        queue_size: int = 16,
        on_fault: FaultSink | None = None,
        name: Callable[[int], str] | None = None,
    ) -> None:
        if codec not in CODECS:
            raise ValueError(f"video codec must be one of {sorted(CODECS)}, not {codec!r}")
        self.directory = directory
        self._on_fault = on_fault
        self._fault: str | None = None
        self._on_segment = on_segment
        self._fps = fps
        self._segment_frames = segment_frames
        self._codec = codec
        self._name = name or (lambda idx: f"seg_{idx:05d}")  # a segment's file stem
        self._fourcc, self._ext = CODECS[codec]
        self._segment: _Segment | None = None
        self._next_idx = 0
        self._drain: Drain[tuple[NDArray[np.uint8], int]] = Drain(
            "video-recorder", queue_size, self._handle, self._close_segment
        )

    @property
    def dropped(self) -> int:
        """Frames dropped because the queue was full."""
        return self._drain.dropped

    def submit(self, image: NDArray[np.uint8], seq: int) -> None:
        """Queue one BGR frame; never blocks (drops the frame when the queue is full)."""
        self._drain.put((image, seq))

    def close(self) -> None:
        """Write every queued frame, close the last segment and stop the thread."""
        self._drain.close()

    def _handle(self, item: tuple[NDArray[np.uint8], int]) -> None:
        try:
            self._write(*item)
        except Exception as exc:  # a broken writer must not kill the recorder thread
            self._report(f"video frame {item[1]} not written: {type(exc).__name__}: {exc}")
            return
        self._report(None)

    def _report(self, fault: str | None) -> None:
        if (fault is None) == (self._fault is None):
            return
        self._fault = fault
        if fault is not None:
            log.error("video %s: %s", self.directory, fault)
        if self._on_fault is not None:
            self._on_fault(fault)

    def _write(self, image: NDArray[np.uint8], seq: int) -> None:
        seg = self._segment
        height, width = image.shape[:2]
        if seg is not None and (seg.n_frames >= self._segment_frames or seg.width != width):
            self._close_segment()
            seg = None
        if seg is None:
            seg = self._segment = self._open_segment(width, height, seq)
        seg.writer.write(np.ascontiguousarray(image))
        seg.n_frames += 1
        seg.last_seq = seq

    def _open_segment(self, width: int, height: int, seq: int) -> _Segment:
        self.directory.mkdir(parents=True, exist_ok=True)
        path = self.directory / f"{self._name(self._next_idx)}{self._ext}"
        writer = self._open_writer(path, width, height)
        seg = _Segment(self._next_idx, path, writer, width, height, seq, seq)
        self._next_idx += 1
        self._on_segment(seg.idx, str(path), self._meta(seg), "recording")
        return seg

    def _open_writer(self, path: Path, width: int, height: int) -> Any:
        return open_writer(self._codec, path, self._fps, width, height)

    def _close_segment(self) -> None:
        seg, self._segment = self._segment, None
        if seg is None:
            return
        try:
            seg.writer.release()
        except Exception as exc:
            self._report(f"video segment {seg.path.name} not finalised: {exc}")
            self._on_segment(seg.idx, str(seg.path), self._meta(seg), "unreadable")
            return
        self._on_segment(seg.idx, str(seg.path), self._meta(seg), "finalised")

    def _meta(self, seg: _Segment) -> dict[str, Any]:
        return {
            "first_seq": seg.first_seq,
            "last_seq": seg.last_seq,
            "n_frames": seg.n_frames,
            "fps": self._fps,
            "width": seg.width,
            "height": seg.height,
            "codec": self._codec,
        }
