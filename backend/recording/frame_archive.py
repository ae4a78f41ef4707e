"""Per-run frame archive: the stream's JPEGs (encoded once for ``/ws``) kept for replay in any
browser, one image per frame (``GET /api/runs/{id}/frames/{seq}.jpg``).

Layout of ``directory``:

* ``frames.jpgs``: the JPEGs back to back, append-only;
* ``frames.idx``: a 16-byte header (``b"PKFRAMES"``, version u32, record size u32), then one
  32-byte little-endian record per frame:
  ``seq i64 | offset u64 | length u32 | t_capture f64 [epoch s] | width u16 | height u16 [px]``.

Crash safety: the writer thread issues one unbuffered ``write`` for a frame's JPEG and only
then one for its record, so every record the kernel holds points at bytes it already holds.
A killed process loses only the frames still queued (at most ``queue_size``); power loss is
bounded by an ``fsync`` every ``fsync_s`` seconds.  The reader stops at the first torn or
out-of-range record, so everything before it stays readable.

Torn writes cost one frame: when a write fails part-way (a full disk), both files are cut
back to the last whole frame, so the next frame's record points at its own bytes, not at
the torn remains of the one before.  A frame whose own bytes are bad (a truncated JPEG) is
"damaged" on its own; its neighbours read as before.  The files are created on the writer's
thread at the first frame, so starting a run never touches the disk on the caller's thread;
every failure (and the first success after one) goes to ``on_fault``.
"""

from __future__ import annotations

import io
import logging
import os
import struct
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from backend.recording.drain import Drain

log = logging.getLogger(__name__)

DATA_NAME = "frames.jpgs"
INDEX_NAME = "frames.idx"
MAGIC = b"PKFRAMES"
VERSION = 1
HEADER = struct.Struct("<8sII")
RECORD = struct.Struct("<qQIdHH")
RECORD_DTYPE = np.dtype(
    [
        ("seq", "<i8"),
        ("offset", "<u8"),
        ("length", "<u4"),
        ("t_capture", "<f8"),
        ("width", "<u2"),
        ("height", "<u2"),
    ]
)
assert RECORD_DTYPE.itemsize == RECORD.size == 32

_Item = tuple[int, float, bytes, int, int]  # seq, t_capture [s], jpeg, width, height [px]


def _write_all(fd: io.FileIO, data: bytes) -> None:
    view = memoryview(data)
    while view:
        n = fd.write(view)
        if not n:  # None only for non-blocking files; 0 would loop forever
            raise OSError(f"cannot write {fd.name!r}")
        view = view[n:]


FaultSink = Callable[[str | None], None]  # a failure's reason, or None when writes work again


class FrameArchiveWriter:
    """Appends ``(seq, t_capture, jpeg)`` frames on its own thread; ``submit`` never blocks."""

    def __init__(
        self,
        directory: Path,
        queue_size: int = 64,
        fsync_s: float = 2.0,
        max_fps: float = 0.0,
        on_fault: FaultSink | None = None,
    ) -> None:
        self.directory = directory
        self.written = 0
        self.failed = 0  # frames lost to a failed write (each costs only itself)
        self.skipped = 0  # above ``max_fps`` [Hz] (0 = keep every frame)
        self._min_dt = 1.0 / max_fps if max_fps > 0 else 0.0
        self._last_t = -float("inf")
        self._fsync_s = fsync_s
        self._last_sync = time.monotonic()
        self._offset = 0  # bytes of whole frames in the data file
        self._index_size = HEADER.size  # bytes of whole records (and the header) in the index
        self._data: io.FileIO | None = None
        self._index: io.FileIO | None = None
        self._on_fault = on_fault
        self._fault: str | None = None
        self._drain: Drain[_Item] = Drain("frame-archive", queue_size, self._handle, self._finish)

    @property
    def dropped(self) -> int:
        """Frames dropped because the queue was full (a slow disk)."""
        return self._drain.dropped

    def submit(self, seq: int, t_capture: float, jpeg: bytes, width: int, height: int) -> None:
        """Queue one encoded frame (drops it, counted in ``dropped``, when the queue is full).

        Frames closer than ``1 / max_fps`` [s] of capture time to the last kept one are skipped:
        a long trial can keep e.g. 5 fps for replay (≈ 0.45 MB/s at 1024 px instead of 2.2)."""
        if t_capture - self._last_t < self._min_dt * 0.999:  # tolerate capture-clock jitter
            self.skipped += 1
            return
        self._last_t = t_capture
        self._drain.put((seq, t_capture, jpeg, width, height))

    def close(self) -> None:
        """Write every queued frame, sync and close both files."""
        self._drain.close()

    def _handle(self, item: _Item) -> None:
        try:
            self.write(*item)
        except OSError as exc:  # a full disk must not kill the thread; later frames retry
            self.failed += 1
            self._report(f"frame {item[0]} not archived: {exc}")
            return
        self._report(None)

    def _report(self, fault: str | None) -> None:
        if (fault is None) == (self._fault is None):
            return  # only changes are reported (and logged)
        self._fault = fault
        if fault is not None:
            log.error("frame archive %s: %s", self.directory, fault)
        if self._on_fault is not None:
            self._on_fault(fault)

    def _finish(self) -> None:
        if self._data is None or self._index is None:
            return
        self.sync()
        self._data.close()
        self._index.close()

    def _open(self) -> tuple[io.FileIO, io.FileIO]:
        if self._data is None or self._index is None:
            self.directory.mkdir(parents=True, exist_ok=True)
            data = io.FileIO(self.directory / DATA_NAME, "w")  # unbuffered: one write() per call
            try:
                index = io.FileIO(self.directory / INDEX_NAME, "w")
            except OSError:
                data.close()
                raise
            try:
                _write_all(index, HEADER.pack(MAGIC, VERSION, RECORD.size))
            except OSError:  # a full disk: the next frame tries again, with no file left open
                data.close()
                index.close()
                raise
            self._data, self._index = data, index
        return self._data, self._index

    def write(self, seq: int, t_capture: float, jpeg: bytes, width: int, height: int) -> None:
        """Append one frame: its JPEG first, then its index record (both unbuffered); a
        failed write cuts both files back to the last whole frame and raises."""
        data, index = self._open()
        record = RECORD.pack(seq, self._offset, len(jpeg), t_capture, width, height)
        try:
            _write_all(data, jpeg)
            _write_all(index, record)
        except OSError:
            _cut(data, self._offset)
            _cut(index, self._index_size)
            raise
        self._offset += len(jpeg)
        self._index_size += RECORD.size
        self.written += 1
        if self._fsync_s > 0 and time.monotonic() - self._last_sync >= self._fsync_s:
            self.sync()

    def sync(self) -> None:
        self._last_sync = time.monotonic()
        for f in (self._data, self._index):  # data before index: records never lead their bytes
            if f is None:
                continue
            try:
                os.fsync(f.fileno())
            except (OSError, ValueError):
                log.warning("fsync of %s failed", f.name)


def _cut(f: io.FileIO, size: int) -> None:
    """Truncate ``f`` to ``size`` bytes and write on from there (a torn write's remains go)."""
    try:
        os.ftruncate(f.fileno(), size)
    except OSError:
        log.exception("cannot cut %s back to %d bytes", f.name, size)
    f.seek(size)


class FrameNotFound(LookupError):
    """A seq outside the archive, or a frame whose bytes are damaged (HTTP 404 + reason)."""


@dataclass(frozen=True, slots=True)
class ArchivedFrame:
    seq: int
    t_capture: float  # Unix epoch [s]
    width: int  # [px]
    height: int  # [px]
    jpeg: bytes


class FrameArchiveReader:
    """Reads an archive that may still be growing: :meth:`refresh` picks up new records."""

    def __init__(self, directory: Path) -> None:
        self.directory = directory
        self.records = np.empty(0, RECORD_DTYPE)
        self._consumed = HEADER.size  # index bytes already parsed
        self._lock = threading.Lock()
        with (directory / INDEX_NAME).open("rb") as f:
            magic, version, size = HEADER.unpack(f.read(HEADER.size).ljust(HEADER.size, b"\0"))
        if magic != MAGIC or version != VERSION or size != RECORD.size:
            raise ValueError(f"{directory / INDEX_NAME} is not a version-{VERSION} frame index")
        self.refresh()

    @staticmethod
    def exists(directory: Path) -> bool:
        return (directory / INDEX_NAME).is_file() and (directory / DATA_NAME).is_file()

    def refresh(self) -> int:
        """Parse records appended since the last call; returns the number of valid frames."""
        with self._lock:
            with (self.directory / INDEX_NAME).open("rb") as f:
                if os.fstat(f.fileno()).st_size < self._consumed:  # rewritten from scratch
                    self.records, self._consumed = np.empty(0, RECORD_DTYPE), HEADER.size
                f.seek(self._consumed)
                tail = f.read()
            data_size = (self.directory / DATA_NAME).stat().st_size  # after the index: see above
            whole = len(tail) - len(tail) % RECORD.size
            new = np.frombuffer(tail[:whole], RECORD_DTYPE)
            good = _valid_prefix(new, data_size, self._last_seq())
            if good:
                self.records = np.concatenate([self.records, new[:good]])
                self._consumed += good * RECORD.size
            return len(self.records)

    def _last_seq(self) -> int | None:
        return int(self.records["seq"][-1]) if len(self.records) else None

    def manifest(self) -> dict[str, Any]:
        """Frame count, seq range, capture-time range [s], measured fps and frame size [px]."""
        r = self.records
        if not len(r):
            return {"count": 0, "first_seq": None, "last_seq": None, "fps": None}
        span = float(r["t_capture"][-1] - r["t_capture"][0])
        return {
            "count": len(r),
            "first_seq": int(r["seq"][0]),
            "last_seq": int(r["seq"][-1]),
            "t_first": float(r["t_capture"][0]),
            "t_last": float(r["t_capture"][-1]),
            "fps": round((len(r) - 1) / span, 3) if span > 0 else None,
            "width": int(r["width"][-1]),
            "height": int(r["height"][-1]),
            "bytes": int(r["offset"][-1] + r["length"][-1]),
        }

    def at_or_before(self, seq: int) -> ArchivedFrame:
        """The newest frame with ``seq' <= seq``; :class:`FrameNotFound` outside the range."""
        r = self.records
        if not len(r):
            raise FrameNotFound("the frame archive is empty")
        first, last = int(r["seq"][0]), int(r["seq"][-1])
        if not first <= seq <= last:
            raise FrameNotFound(f"seq {seq} is outside the archived frames {first}..{last}")
        rec = r[int(np.searchsorted(r["seq"], seq, side="right")) - 1]
        with (self.directory / DATA_NAME).open("rb") as f:
            f.seek(int(rec["offset"]))
            jpeg = f.read(int(rec["length"]))
        if len(jpeg) != int(rec["length"]) or jpeg[:2] != b"\xff\xd8" or jpeg[-2:] != b"\xff\xd9":
            raise FrameNotFound(f"archived frame {int(rec['seq'])} is damaged")
        return ArchivedFrame(
            int(rec["seq"]), float(rec["t_capture"]), int(rec["width"]), int(rec["height"]), jpeg
        )


def _valid_prefix(new: np.ndarray, data_size: int, last_seq: int | None) -> int:
    """How many leading records lie inside the data file with strictly increasing seq."""
    if not len(new):
        return 0
    inside = new["offset"] + new["length"] <= data_size
    seqs = new["seq"]
    prev = np.concatenate([[last_seq if last_seq is not None else np.iinfo(np.int64).min], seqs])
    increasing = seqs > prev[:-1]
    ok = inside & increasing
    return int(len(new) if ok.all() else np.argmin(ok))
