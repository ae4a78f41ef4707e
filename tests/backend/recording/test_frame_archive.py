"""Frame archive: round trip, nearest-at-or-before lookup, growth while read, and crash safety
(torn files and a writer process killed mid-write keep every earlier frame readable)."""

from __future__ import annotations

import errno
import io
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

from backend.recording import frame_archive
from backend.recording.frame_archive import (
    DATA_NAME,
    HEADER,
    INDEX_NAME,
    RECORD,
    FrameArchiveReader,
    FrameArchiveWriter,
    FrameNotFound,
)
from backend.service.broadcast import EncodedFrame, FrameEncoder, RunSinks
from backend.settings import REPO_ROOT


def jpeg(value: int, size: tuple[int, int] = (48, 64)) -> bytes:
    img = np.full((*size, 3), value % 256, np.uint8)
    ok, buf = cv2.imencode(".jpg", img)
    assert ok
    return bytes(buf)


def write(directory: Path, seqs: list[int]) -> None:
    w = FrameArchiveWriter(directory, fsync_s=0)
    for seq in seqs:
        w.submit(seq, 1000.0 + seq / 25, jpeg(seq * 10), 64, 48)
    w.close()
    assert w.dropped == 0 and w.written == len(seqs)


def test_round_trip_manifest_and_lookup_at_or_before(tmp_path: Path) -> None:
    seqs = [10, 11, 12, 15, 16, 20]  # gaps: frames the encoder dropped (latest wins)
    write(tmp_path, seqs)
    r = FrameArchiveReader(tmp_path)
    m = r.manifest()
    assert (m["count"], m["first_seq"], m["last_seq"]) == (6, 10, 20)
    assert (m["width"], m["height"]) == (64, 48)
    assert m["fps"] == pytest.approx(5 / (10 / 25))
    for asked, got in [(10, 10), (12, 12), (13, 12), (14, 12), (19, 16), (20, 20)]:
        frame = r.at_or_before(asked)
        assert frame.seq == got and frame.t_capture == pytest.approx(1000 + got / 25)
        img = cv2.imdecode(np.frombuffer(frame.jpeg, np.uint8), cv2.IMREAD_GRAYSCALE)
        assert img is not None and abs(int(img.mean()) - got * 10 % 256) <= 2
    for outside in (9, 21, -1):
        with pytest.raises(FrameNotFound, match="outside"):
            r.at_or_before(outside)


def test_max_fps_keeps_one_frame_per_period(tmp_path: Path) -> None:
    w = FrameArchiveWriter(tmp_path, fsync_s=0, max_fps=5)
    for seq in range(50):  # 2 s at 25 fps
        w.submit(seq, 100.0 + seq / 25, jpeg(seq), 64, 48)
    w.close()
    assert (w.written, w.skipped) == (10, 40)
    assert FrameArchiveReader(tmp_path).records["seq"].tolist() == list(range(0, 50, 5))


def test_the_encoder_archives_the_very_jpeg_it_streams(tmp_path: Path) -> None:
    streamed: list[EncodedFrame] = []
    done = threading.Event()

    def publish(frame: EncodedFrame) -> None:
        streamed.append(frame)
        done.set()

    enc = FrameEncoder(publish, max_width=320, quality=70)
    archive = FrameArchiveWriter(tmp_path, fsync_s=0)
    enc.sinks = RunSinks(archive=archive)
    enc.submit(np.random.default_rng(1).integers(0, 255, (480, 640, 3), np.uint8), 7, 123.5)
    assert done.wait(10)
    enc.close()
    archive.close()
    frame = FrameArchiveReader(tmp_path).at_or_before(7)
    assert frame.jpeg == streamed[0].jpeg  # the same bytes: encoded once, for both
    assert (frame.seq, frame.t_capture, frame.width, frame.height) == (7, 123.5, 320, 240)


def test_reader_picks_up_frames_appended_while_it_is_open(tmp_path: Path) -> None:
    w = FrameArchiveWriter(tmp_path, fsync_s=0)
    w.write(1, 1.0, jpeg(1), 64, 48)
    r = FrameArchiveReader(tmp_path)
    assert r.manifest()["count"] == 1
    for seq in range(2, 6):
        w.write(seq, float(seq), jpeg(seq), 64, 48)
    assert r.refresh() == 5 and r.at_or_before(5).seq == 5
    w.close()
    write(tmp_path, [7, 8])  # the same directory written anew (a reused data dir)
    assert r.refresh() == 2 and r.manifest()["first_seq"] == 7


def test_torn_tail_is_ignored_and_the_prefix_stays_readable(tmp_path: Path) -> None:
    write(tmp_path, list(range(8)))
    idx, data = tmp_path / INDEX_NAME, tmp_path / DATA_NAME
    full = data.stat().st_size
    with idx.open("r+b") as f:  # a torn last record (killed mid-write of the index)
        f.truncate(HEADER.size + 7 * RECORD.size + 13)
    assert FrameArchiveReader(tmp_path).manifest()["last_seq"] == 6
    lengths = [len(jpeg(s * 10)) for s in range(8)]
    with data.open("r+b") as f:  # data lost behind records (power loss without fsync)
        f.truncate(full - lengths[-1] - lengths[-2] + 5)
    r = FrameArchiveReader(tmp_path)
    assert r.manifest()["last_seq"] == 5  # record 6 points past the end of the data file
    assert r.at_or_before(5).seq == 5
    with pytest.raises(FrameNotFound, match="outside"):
        r.at_or_before(6)


def test_damaged_frame_bytes_are_reported_not_served(tmp_path: Path) -> None:
    write(tmp_path, [1, 2, 3])
    with (tmp_path / DATA_NAME).open("r+b") as f:
        f.seek(len(jpeg(10)))  # the start of frame 2
        f.write(b"\0\0")
    r = FrameArchiveReader(tmp_path)
    assert r.at_or_before(1).seq == 1
    with pytest.raises(FrameNotFound, match="damaged"):
        r.at_or_before(2)


class TornWrites:
    """Makes the n-th ``write`` of a file put down only part of its bytes, then fail."""

    def __init__(self, fail_at: int, keep: int) -> None:
        self.calls, self.fail_at, self.keep = 0, fail_at, keep
        self.real = frame_archive._write_all

    def __call__(self, fd: io.FileIO, data: bytes) -> None:
        self.calls += 1
        if self.calls == self.fail_at:
            fd.write(bytes(data)[: self.keep])  # what reached the disk before it filled up
            raise OSError(errno.ENOSPC, "No space left on device")
        self.real(fd, data)


def test_a_run_started_on_a_full_disk_leaves_no_file_open_and_archives_once_there_is_room(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    opened: list[io.FileIO] = []
    real_fileio = io.FileIO

    def tracked(*args: object, **kwargs: object) -> io.FileIO:
        f = real_fileio(*args, **kwargs)  # type: ignore[arg-type]
        opened.append(f)
        return f

    monkeypatch.setattr(io, "FileIO", tracked)  # the archive opens its files through io
    torn = TornWrites(fail_at=1, keep=0)  # the header of the first try finds no room
    monkeypatch.setattr(frame_archive, "_write_all", torn)
    w = FrameArchiveWriter(tmp_path, fsync_s=0)
    w.submit(1, 1000.0, jpeg(10), 64, 48)
    w.submit(2, 1000.04, jpeg(20), 64, 48)
    w.close()
    assert (w.written, w.failed) == (1, 1)
    assert len(opened) == 4 and all(f.closed for f in opened)  # the first two closed at once
    assert FrameArchiveReader(tmp_path).records["seq"].tolist() == [2]


@pytest.mark.parametrize(
    ("which", "keep"), [("jpeg", 100), ("record", 13)], ids=["torn-jpeg", "torn-record"]
)
def test_a_torn_write_costs_one_frame_not_the_rest_of_the_archive(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, which: str, keep: int
) -> None:
    # writes: 1 = header, then jpeg, record per frame; frame 3 (seq 12) is the torn one
    torn = TornWrites(fail_at=1 + 2 * 3 + (1 if which == "jpeg" else 2), keep=keep)
    monkeypatch.setattr(frame_archive, "_write_all", torn)
    faults: list[str | None] = []
    w = FrameArchiveWriter(tmp_path, fsync_s=0, on_fault=faults.append)
    for seq in range(10, 20):
        w.submit(seq, 1000.0 + seq / 25, jpeg(seq * 10), 64, 48)
    w.close()
    assert (w.written, w.failed) == (9, 1)
    assert len(faults) == 2 and "13" in str(faults[0]) and faults[1] is None  # fault, then ok
    r = FrameArchiveReader(tmp_path)
    assert r.records["seq"].tolist() == [10, 11, 12, 14, 15, 16, 17, 18, 19]
    for seq in r.records["seq"].tolist():  # every other frame is whole, none "damaged"
        frame = r.at_or_before(seq)
        img = cv2.imdecode(np.frombuffer(frame.jpeg, np.uint8), cv2.IMREAD_GRAYSCALE)
        assert img is not None  # cv2 returns None for an undecodable buffer
        assert frame.seq == seq and abs(int(img.mean()) - seq * 10 % 256) <= 2
    assert r.at_or_before(13).seq == 12  # the lost frame answers with the one before it


def test_a_truncated_jpeg_is_the_only_damaged_frame(tmp_path: Path) -> None:
    w = FrameArchiveWriter(tmp_path, fsync_s=0)
    for seq in range(10):
        image = jpeg(seq * 10)
        w.submit(seq, float(seq), image[: len(image) // 2] if seq == 4 else image, 64, 48)
    w.close()
    r = FrameArchiveReader(tmp_path)
    with pytest.raises(FrameNotFound, match="frame 4 is damaged"):
        r.at_or_before(4)
    assert [r.at_or_before(s).seq for s in (0, 1, 2, 3, 5, 6, 7, 8, 9)] == [
        0,
        1,
        2,
        3,
        5,
        6,
        7,
        8,
        9,
    ]


def test_folders_are_made_on_the_writer_thread_and_a_failure_is_reported(
    tmp_path: Path,
) -> None:
    (tmp_path / "frames").write_text("a file where the folder should be")
    faults: list[str | None] = []
    w = FrameArchiveWriter(tmp_path / "frames" / "run_000001", on_fault=faults.append)
    w.submit(1, 1.0, jpeg(1), 64, 48)  # returns at once: nothing was touched yet
    w.close()
    assert (w.written, w.failed) == (0, 1) and "not archived" in str(faults[0])


def test_not_an_archive_is_rejected(tmp_path: Path) -> None:
    (tmp_path / INDEX_NAME).write_bytes(b"something else entirely")
    (tmp_path / DATA_NAME).write_bytes(b"")
    with pytest.raises(ValueError, match="frame index"):
        FrameArchiveReader(tmp_path)


WRITER = """
import sys, time
from pathlib import Path
import numpy as np, cv2
from backend.recording.frame_archive import FrameArchiveWriter
w = FrameArchiveWriter(Path(sys.argv[1]), fsync_s=0)
rng = np.random.default_rng(0)
seq = 0
while True:
    ok, buf = cv2.imencode(".jpg", rng.integers(0, 255, (240, 320, 3), dtype=np.uint8))
    w.write(seq, time.time(), bytes(buf), 320, 240)
    seq += 1
    if seq == 20:
        print("ready", flush=True)
"""


def test_a_writer_killed_mid_write_loses_nothing_before_the_kill(tmp_path: Path) -> None:
    env = os.environ | {"PYTHONPATH": str(REPO_ROOT)}
    proc = subprocess.Popen(
        [sys.executable, "-c", WRITER, str(tmp_path)], env=env, stdout=subprocess.PIPE, text=True
    )
    assert proc.stdout is not None and proc.stdout.readline().strip() == "ready"
    time.sleep(0.3)  # keep writing ~100 kB random JPEGs, then SIGKILL wherever it is
    proc.send_signal(signal.SIGKILL)
    proc.wait(10)
    proc.stdout.close()
    r = FrameArchiveReader(tmp_path)
    m = r.manifest()
    assert m["count"] >= 20 and m["first_seq"] == 0 and m["last_seq"] == m["count"] - 1
    for seq in range(m["count"]):
        frame = r.at_or_before(seq)
        img = cv2.imdecode(np.frombuffer(frame.jpeg, np.uint8), cv2.IMREAD_COLOR)
        assert frame.seq == seq and img is not None and img.shape == (240, 320, 3)
