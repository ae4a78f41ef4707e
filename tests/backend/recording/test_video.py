"""Video segments: files cv2 can read back, mapped to frame sequence numbers."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest

from backend.recording.video import VideoRecorder


@pytest.mark.parametrize("codec", ["h264", "mp4v", "vp80"])
def test_segments_roll_over_and_map_sequence_numbers(tmp_path: Path, codec: str) -> None:
    segments: dict[int, tuple[str, dict[str, Any]]] = {}
    states: list[tuple[int, str]] = []

    def sink(i: int, p: str, m: dict[str, Any], state: str) -> None:
        segments[i] = (p, m)
        states.append((i, state))

    rec = VideoRecorder(tmp_path, sink, segment_frames=4, codec=codec)
    for seq in range(10, 20):
        rec.submit(np.full((48, 64, 3), seq * 10, np.uint8), seq)
    rec.close()
    assert rec.dropped == 0
    ranges = [(m["first_seq"], m["last_seq"], m["n_frames"]) for _, m in segments.values()]
    assert ranges == [(10, 13, 4), (14, 17, 4), (18, 19, 2)]
    assert states == [(i, s) for i in range(3) for s in ("recording", "finalised")]
    cap = cv2.VideoCapture(segments[0][0])
    n = 0
    while cap.read()[0]:
        n += 1
    assert n == 4


def test_unknown_codec_is_rejected(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="codec"):
        VideoRecorder(tmp_path, lambda *a: None, codec="h265")


def test_h264_frames_come_back_as_they_went_in_and_odd_sizes_are_trimmed(tmp_path: Path) -> None:
    """Frames of distinct gray levels decode (through OpenCV's FFmpeg) in order and close to
    their level; a 65×49 frame is written as 64×48 (yuv420p needs even sizes)."""
    segments: dict[int, tuple[str, dict[str, Any]]] = {}
    rec = VideoRecorder(tmp_path, lambda i, p, m, s: segments.update({i: (p, m)}), codec="h264")
    levels = [40, 90, 140, 190, 240]
    for seq, level in enumerate(levels):
        rec.submit(np.full((49, 65, 3), level, np.uint8), seq)
    rec.close()
    path, meta = segments[0]
    assert path.endswith(".mp4") and meta["n_frames"] == 5
    cap = cv2.VideoCapture(path)
    got = []
    while (frame := cap.read())[0]:
        got.append(frame[1])
    assert [f.shape for f in got] == [(48, 64, 3)] * 5
    assert [float(f.mean()) for f in got] == pytest.approx(levels, abs=3)
