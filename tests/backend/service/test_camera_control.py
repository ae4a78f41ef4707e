"""The one-shot auto-exposure against a camera whose frames are as bright as k × exposure,
clipped at 255: it converges from a saturated or a dark start, stops at a limit, and says so
when the camera has no exposure or sends no frames."""

from __future__ import annotations

import threading
from collections.abc import Iterator, Mapping

import numpy as np
import pytest

from backend.service.camera_control import (
    AUTO_TARGET_LEVEL,
    AUTO_TOLERANCE,
    FrameWatch,
    NoFrames,
    auto_expose,
)
from hardware.camera_settings import NoSettings, check_change
from hardware.protocols import CameraSettings, Frame, SettingName, SettingRange, UnsupportedSetting


class LinearCamera:
    """Frames of gray level k × exposure (clipped), published every 2 ms into ``watch``."""

    def __init__(self, watch: FrameWatch, k: float, exposure: float, top: float = 100.0) -> None:
        self.watch, self.k, self.exposure = watch, k, exposure
        self._limits: dict[SettingName, SettingRange] = {"exposure_ms": SettingRange(0.01, top)}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        seq = 0
        while not self._stop.wait(0.002):
            level = min(255.0, self.k * self.exposure)
            self.watch.publish(Frame(np.full((8, 8, 3), round(level), np.uint8), 0.0, seq))
            seq += 1

    def close(self) -> None:
        self._stop.set()
        self._thread.join()

    def limits(self) -> Mapping[SettingName, SettingRange]:
        return self._limits

    def settings(self) -> CameraSettings:
        return CameraSettings(exposure_ms=self.exposure)

    def configure(self, change: CameraSettings) -> CameraSettings:
        check_change(change, self._limits, "linear")
        if change.exposure_ms is not None:
            self.exposure = change.exposure_ms
        return self.settings()


@pytest.fixture
def watch() -> Iterator[FrameWatch]:
    yield FrameWatch()


@pytest.mark.parametrize("start", [50.0, 0.05, 2.0])  # saturated, nearly black, near
def test_it_converges_from_any_start(watch: FrameWatch, start: float) -> None:
    cam = LinearCamera(watch, k=20.0, exposure=start)
    try:
        result = auto_expose(cam, watch)
    finally:
        cam.close()
    assert result.converged, result
    assert abs(result.mean - AUTO_TARGET_LEVEL) <= AUTO_TOLERANCE * AUTO_TARGET_LEVEL + 0.5
    assert result.exposure_ms == pytest.approx(AUTO_TARGET_LEVEL / 20.0, rel=0.05)


def test_it_stops_at_the_longest_exposure_when_the_light_is_too_dim(watch: FrameWatch) -> None:
    cam = LinearCamera(watch, k=1.0, exposure=10.0, top=40.0)  # 40 at most, short of 190
    try:
        result = auto_expose(cam, watch)
    finally:
        cam.close()
    assert (result.stopped_by, result.exposure_ms, result.converged) == ("limit", 40.0, False)
    assert result.mean == pytest.approx(40.0, abs=0.5)


def test_no_exposure_or_no_frames_is_said(watch: FrameWatch) -> None:
    with pytest.raises(UnsupportedSetting, match="no exposure"):
        auto_expose(NoSettings(), watch)
    cam = LinearCamera(watch, k=20.0, exposure=1.0)
    cam.close()  # no more frames
    with pytest.raises(NoFrames, match="no camera frame"):
        auto_expose(cam, watch, frame_timeout_s=0.2)
