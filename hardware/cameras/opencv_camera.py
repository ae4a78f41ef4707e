"""``OpenCVCamera``: a V4L2/DirectShow device index or a stream URL through cv2.VideoCapture."""

from __future__ import annotations

import time
from collections.abc import Mapping

import cv2
import numpy as np

from hardware.cameras.base import CameraUnavailable, CaptureCamera, Grab
from hardware.protocols import CameraSettings, SettingName, SettingRange

#: V4L2's ``exposure_time_absolute``, which OpenCV's CAP_PROP_EXPOSURE is on Linux, counts
#: 100 µs units; CAP_PROP_AUTO_EXPOSURE is 1 (manual) or 3 (aperture priority: auto).
V4L2_EXPOSURE_UNIT_MS = 0.1
V4L2_AUTO, V4L2_MANUAL = 3.0, 1.0
#: Settings by capture backend.  Only V4L2 gives exposure a known unit; gain is in driver
#: units everywhere (not dB), so it is not offered; files and streams have none.
V4L2_LIMITS: dict[SettingName, SettingRange] = {
    "exposure_ms": SettingRange(0.1, 1000.0),
    "fps": SettingRange(1.0, 240.0),
    "auto_exposure": SettingRange(0.0, 1.0),
}
DEVICE_LIMITS: dict[SettingName, SettingRange] = {"fps": SettingRange(1.0, 240.0)}


class OpenCVCamera(CaptureCamera):
    """``source`` is a device index (0, 1, …) or a URL/path (rtsp://, http://, a file).

    After ``max_failures`` consecutive failed grabs the camera is declared dead (DeviceFault
    on the next read).  ``width``/``height`` [px] and ``fps`` [Hz] are requests the driver may
    ignore.  ``lockstep`` delivers every frame of a finite source (see CaptureCamera).

    Settings (:data:`V4L2_LIMITS`): a V4L2 device has exposure [ms], frame rate [Hz] and its
    own auto-exposure; another device (DirectShow, Media Foundation) only the frame rate; a
    file or a stream none.  Each is read back from the driver, which may round or clamp it.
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
        backend = self._cap.getBackendName() if isinstance(source, int) else "stream"
        self._limits = (
            V4L2_LIMITS if backend == "V4L2" else DEVICE_LIMITS if isinstance(source, int) else {}
        )
        self._start()

    def limits(self) -> Mapping[SettingName, SettingRange]:
        return self._limits

    def _apply_settings(self, change: CameraSettings) -> None:
        cap = self._cap
        if change.auto_exposure is not None:
            cap.set(cv2.CAP_PROP_AUTO_EXPOSURE, V4L2_AUTO if change.auto_exposure else V4L2_MANUAL)
        if change.exposure_ms is not None:
            cap.set(cv2.CAP_PROP_AUTO_EXPOSURE, V4L2_MANUAL)  # a set exposure means manual
            cap.set(cv2.CAP_PROP_EXPOSURE, change.exposure_ms / V4L2_EXPOSURE_UNIT_MS)
        if change.fps is not None:
            cap.set(cv2.CAP_PROP_FPS, change.fps)

    def _read_settings(self) -> CameraSettings:
        cap, have = self._cap, self._limits
        return CameraSettings(
            exposure_ms=cap.get(cv2.CAP_PROP_EXPOSURE) * V4L2_EXPOSURE_UNIT_MS
            if "exposure_ms" in have else None,
            fps=cap.get(cv2.CAP_PROP_FPS) if "fps" in have else None,
            auto_exposure=cap.get(cv2.CAP_PROP_AUTO_EXPOSURE) == V4L2_AUTO
            if "auto_exposure" in have else None,
        )  # fmt: skip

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
