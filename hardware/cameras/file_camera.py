"""``FileCamera``: replay of a recorded video for offline runs and regression tests.

``pace="recorded"`` releases each frame at its recorded timestamp (latest frame wins, like a
live camera); ``pace="fast"`` releases frames as fast as the reader takes them, none dropped.
Frame.t_capture is on the recording's timeline: open time [s, monotonic] + recorded time.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Literal

import cv2
import numpy as np

from hardware.cameras.base import CameraUnavailable, CaptureCamera, EndOfStream, Grab


class FileCamera(CaptureCamera):
    def __init__(self, path: str | Path, pace: Literal["recorded", "fast"] = "recorded") -> None:
        if pace not in ("recorded", "fast"):
            raise ValueError(f"pace must be 'recorded' or 'fast', got {pace!r}")
        super().__init__(Path(path).name, lockstep=pace == "fast")
        self._cap = cv2.VideoCapture(str(path))
        if not self._cap.isOpened():
            raise CameraUnavailable(f"cannot open video {path}")
        fps = self._cap.get(cv2.CAP_PROP_FPS)
        self.fps = fps if fps > 0 else 25.0
        self._pace = pace
        self._index = 0
        self._t0 = time.monotonic()
        self._start()

    def _grab(self) -> Grab | None:
        ok, image = self._cap.read()
        if not ok:
            raise EndOfStream("end of recording")
        t_rec = self.recorded_time(self._index)
        self._index += 1
        due = self._t0 + t_rec
        if self._pace == "recorded":
            self._stop.wait(max(0.0, due - time.monotonic()))
        return np.asarray(image, dtype=np.uint8), due

    def recorded_time(self, index: int) -> float:
        """Timestamp [s] of frame ``index`` from the container (after a read), else index/fps."""
        msec = self._cap.get(cv2.CAP_PROP_POS_MSEC)
        if index > 0 and msec <= 0:
            return index / self.fps
        return msec / 1000.0

    def _release(self) -> None:
        self._cap.release()
