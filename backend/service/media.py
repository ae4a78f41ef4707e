"""Recording on demand (issue #17 item 5), independent of runs: clips of the live stream and
snapshots of one frame.

A *clip* is the streamed frames (the encoder's downscaled raw frames, as a run's video) from
Record until Stop, written as H.264 segments by a :class:`VideoRecorder` on its own thread, in
``<data>/clips/`` under names that say what and when:
``clip-0003_2026-12-17T10-04-05Z_segment-00.mp4``.  A *snapshot* is the newest frame at full
size as a PNG plus its telemetry as JSON (``snap_2026-12-17T10-04-05Z_seq-000123.png`` /
``.json``); the dashboard saves its own annotated view beside it.  File names are made here
and only looked up by exact name, never joined from a request.
"""

from __future__ import annotations

import contextlib
import json
import re
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import cv2

from backend.recording.video import VideoRecorder
from backend.telemetry import TelemetryMessage
from hardware.protocols import Frame

CLIP = re.compile(r"^clip-(\d{4})_(\d{4}-\d\d-\d\dT\d\d-\d\d-\d\dZ)_segment-(\d\d)\.mp4$")
SNAPSHOT = re.compile(r"^snap_\d{4}-\d\d-\d\dT\d\d-\d\d-\d\dZ_seq-\d{6,}\.(png|json)$")


def utc_stamp(t: float) -> str:
    """``2026-12-17T10-04-05Z`` for epoch seconds ``t`` (a file-name-safe ISO 8601)."""
    return time.strftime("%Y-%m-%dT%H-%M-%SZ", time.gmtime(t))


@dataclass(frozen=True, slots=True)
class ClipFile:
    """One clip segment on disk: its file name, clip number, start, segment index, size."""

    name: str
    clip: int
    started: str
    segment: int
    bytes: int


class MediaUnavailable(RuntimeError):
    """No frame yet, or the disk refused the file (the reason is in the message)."""


class Clips:
    """Clips of the stream: at most one recording at a time."""

    def __init__(self, directory: Path, fps: float, segment_frames: int) -> None:
        self.directory = directory
        self._fps, self._segment_frames = fps, segment_frames
        self._lock = threading.Lock()
        self._recorder: VideoRecorder | None = None
        self._current: tuple[int, str] | None = None
        self._closing: set[int] = set()  # clips whose last segment is being finalised
        self.fault: str | None = None  # the recording's last write failure, if any
        self.closed = threading.Event()  # set each time a clip's files are final (tests wait)

    @property
    def recording(self) -> tuple[int, str] | None:
        """(clip number, start stamp) while recording."""
        return self._current

    def start(self) -> tuple[VideoRecorder, int, str]:
        """A new clip's recorder (the caller attaches it to the encoder); refuses a second."""
        with self._lock:
            if self._current is not None:
                raise MediaUnavailable(f"clip {self._current[0]} is already recording")
            number = 1 + max((f.clip for f in self._all()), default=0)
            stamp = utc_stamp(time.time())
            prefix = f"clip-{number:04d}_{stamp}_segment-"
            self.fault = None
            recorder = VideoRecorder(
                self.directory,
                lambda idx, path, meta, state: None,
                fps=self._fps,
                segment_frames=self._segment_frames,
                codec="h264",
                on_fault=self._on_fault,
                name=lambda idx: f"{prefix}{idx:02d}",
            )
            self._recorder, self._current = recorder, (number, stamp)
            return recorder, number, stamp

    def stop(self) -> tuple[int, str] | None:
        """Stop recording (the last segment is finalised on a thread of its own)."""
        with self._lock:
            recorder, current = self._recorder, self._current
            self._recorder, self._current = None, None
            if current is not None:
                self._closing.add(current[0])
        if recorder is not None and current is not None:
            threading.Thread(
                target=self._close, args=(recorder, current[0]), name="clip-close", daemon=True
            ).start()
        return current

    def _close(self, recorder: VideoRecorder, number: int) -> None:
        try:
            recorder.close()
        finally:
            with self._lock:
                self._closing.discard(number)
            self.closed.set()

    def files(self) -> list[ClipFile]:
        """Every finished segment on disk (a segment being written is left out), newest first."""
        with self._lock:
            busy = self._closing | ({self._current[0]} if self._current is not None else set())
        done = (f for f in self._all() if f.clip not in busy)
        return sorted(done, key=lambda f: (-f.clip, f.segment))

    def _all(self) -> list[ClipFile]:
        """Every clip file, finished or not (the next clip's number counts them all)."""
        if not self.directory.is_dir():
            return []
        found = ((CLIP.match(p.name), p) for p in self.directory.iterdir())
        return [ClipFile(p.name, int(m.group(1)), m.group(2), int(m.group(3)), p.stat().st_size)
                for m, p in found if m is not None]  # fmt: skip

    def path(self, name: str) -> Path | None:
        """The file of a finished segment named exactly ``name``, or None."""
        return next((self.directory / f.name for f in self.files() if f.name == name), None)

    def _on_fault(self, reason: str | None) -> None:
        self.fault = reason


def snapshot(directory: Path, frame: Frame | None, message: TelemetryMessage | None) -> str:
    """Write the frame (full size, PNG) and its telemetry (JSON); the shared file stem."""
    if frame is None or message is None:
        raise MediaUnavailable("no camera frame yet")
    stem = f"snap_{utc_stamp(time.time())}_seq-{frame.seq:06d}"
    ok, png = cv2.imencode(".png", frame.image)
    if not ok:
        raise MediaUnavailable("the frame could not be encoded as PNG")
    row = json.dumps(message.model_dump(mode="json")).encode()
    files = {directory / f"{stem}.png": png.tobytes(), directory / f"{stem}.json": row}
    try:
        directory.mkdir(parents=True, exist_ok=True)
        for path, data in files.items():
            path.write_bytes(data)
    except OSError as exc:
        for path in files:  # both or neither
            with contextlib.suppress(OSError):
                path.unlink(missing_ok=True)
        raise MediaUnavailable(f"snapshot not written: {exc.strerror or exc}") from exc
    return stem
