"""Video segments: files cv2 can read back, mapped to frame sequence numbers."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest

from backend.recording.video import VideoRecorder


@pytest.mark.parametrize("codec", ["mp4v", "vp80"])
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
