"""``OpenCVCamera``: a V4L2/DirectShow device index or a stream URL through cv2.VideoCapture."""

from __future__ import annotations

import time

import cv2
import numpy as np

from hardware.cameras.base import CameraUnavailable, CaptureCamera, Grab


class OpenCVCamera(CaptureCamera):
    """``source`` is a device index (0, 1, …) or a URL/path (rtsp://, http://, a file).

    After ``max_failures`` consecutive failed grabs the camera is declared dead (DeviceFault
    on the next read).  ``width``/``height`` [px] and ``fps`` [Hz] are requests the driver may
    ignore.  ``lockstep`` delivers every frame of a finite source (see CaptureCamera).
    """

    def __init__(
        self,
        source: int | str = 0,
        width: int | None = None,
        height: int | None = None,
        fps: float | None = None,
        max_failures: int = 50,
        lockstep: bool = False,
    ) -> None:
        super().__init__(f"opencv:{source}", lockstep=lockstep)
        self._cap = cv2.VideoCapture(source)
        if not self._cap.isOpened():
            raise CameraUnavailable(f"OpenCV cannot open camera source {source!r}")
        for prop, value in (
            (cv2.CAP_PROP_FRAME_WIDTH, width),
            (cv2.CAP_PROP_FRAME_HEIGHT, height),
            (cv2.CAP_PROP_FPS, fps),
        ):
            if value is not None:
                self._cap.set(prop, float(value))
        self._max_failures = max_failures
        self._failures = 0
        self._start()

    def _grab(self) -> Grab | None:
        ok, image = self._cap.read()
        t_capture = time.monotonic()
        if ok:
            self._failures = 0
            return np.asarray(image, dtype=np.uint8), t_capture
        self._failures += 1
        if self._failures >= self._max_failures:
            raise CameraUnavailable(f"{self._failures} consecutive failed grabs")
        self._stop.wait(0.01)
        return None

    def _release(self) -> None:
        self._cap.release()
