"""Cameras: FileCamera replay with timestamps, latest-frame-wins, frame timeouts, failures."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

from hardware.cameras import (
    CameraUnavailable,
    CaptureCamera,
    EndOfStream,
    FileCamera,
    OpenCVCamera,
    SpinnakerCamera,
)
from hardware.cameras.base import Grab
from hardware.protocols import CameraSettings, CameraTimeout, DeviceFault, UnsupportedSetting


def write_clip(path: Path, n: int, fps: float) -> Path:
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*"MJPG"), fps, (64, 48))
    assert writer.isOpened()
    for i in range(n):
        writer.write(np.full((48, 64, 3), 10 + 12 * i, np.uint8))
    writer.release()
    return path


def brightness_index(frame_image: np.ndarray) -> int:
    return round((float(frame_image.mean()) - 10) / 12)


def test_fast_replay_delivers_every_frame_with_recorded_timestamps(tmp_path: Path) -> None:
    clip = write_clip(tmp_path / "clip.avi", n=12, fps=5.0)  # 2.4 s of recording
    cam = FileCamera(clip, pace="fast")
    start = time.monotonic()
    frames = [cam.read(timeout=2.0) for _ in range(12)]
    elapsed = time.monotonic() - start
    with pytest.raises(EndOfStream):
        cam.read(timeout=2.0)
    cam.close()
    assert [f.seq for f in frames] == list(range(12))
    assert [brightness_index(f.image) for f in frames] == list(range(12))
    assert frames[0].image.shape == (48, 64, 3) and frames[0].image.dtype == np.uint8
    np.testing.assert_allclose(np.diff([f.t_capture for f in frames]), 0.2, atol=1e-6)
    assert elapsed < 1.5  # faster than real time


def test_recorded_pace_replays_at_the_recorded_rate(tmp_path: Path) -> None:
    clip = write_clip(tmp_path / "clip.avi", n=6, fps=10.0)
    cam = FileCamera(clip)
    frames = [cam.read(timeout=2.0)]
    t_first = time.monotonic()
    while True:
        try:
            frames.append(cam.read(timeout=2.0))
        except EndOfStream:
            break
    span = time.monotonic() - t_first
    cam.close()
    seqs = [f.seq for f in frames]
    assert seqs == sorted(set(seqs)) and seqs[-1] == 5
    assert span >= 0.4  # five intervals of 100 ms
    for f in frames:
        assert brightness_index(f.image) == f.seq
        assert f.t_capture == pytest.approx(frames[0].t_capture + 0.1 * f.seq, abs=1e-6)


def test_latest_frame_wins(tmp_path: Path) -> None:
    clip = write_clip(tmp_path / "clip.avi", n=20, fps=20.0)
    cam = FileCamera(clip)
    first = cam.read(timeout=2.0)
    time.sleep(0.35)  # the reader falls behind by several frames
    newest = cam.read(timeout=2.0)
    cam.close()
    assert newest.seq >= first.seq + 4


def test_frame_timeout_fires_on_a_stalled_source(tmp_path: Path) -> None:
    clip = write_clip(tmp_path / "slow.avi", n=3, fps=2.0)  # a frame every 500 ms
    cam = FileCamera(clip)
    cam.read(timeout=2.0)
    start = time.monotonic()
    with pytest.raises(CameraTimeout) as info:
        cam.read(timeout=0.1)
    assert not isinstance(info.value, EndOfStream)
    assert 0.09 <= time.monotonic() - start < 2.0  # raised, not the frame due 0.5 s later
    assert cam.read(timeout=2.0).seq == 1
    cam.close()


class BlockingCamera(CaptureCamera):
    """A source whose driver call hangs until released (a stalled USB camera)."""

    def __init__(self) -> None:
        super().__init__("blocking")
        self.release = threading.Event()
        self._start()

    def _grab(self) -> Grab | None:
        self.release.wait()
        self.release.clear()
        return np.zeros((4, 4), np.uint8), time.monotonic()


def test_capture_thread_stall_times_out_and_recovers() -> None:
    cam = BlockingCamera()
    with pytest.raises(CameraTimeout):
        cam.read(timeout=0.1)
    cam.release.set()
    frame = cam.read(timeout=1.0)
    assert frame.seq == 0 and frame.image.shape == (4, 4, 3)  # gray converted to BGR
    cam.release.set()
    cam.close()
    with pytest.raises(DeviceFault, match="closed"):
        cam.read(timeout=0.1)


class FailingCamera(CaptureCamera):
    def __init__(self) -> None:
        super().__init__("failing")
        self._start()

    def _grab(self) -> Grab | None:
        raise RuntimeError("USB transfer error")


def test_capture_errors_become_device_faults() -> None:
    cam = FailingCamera()
    with pytest.raises(DeviceFault, match="USB transfer error"):
        cam.read(timeout=1.0)
    cam.close()


def test_opencv_camera_reads_a_url_or_path(tmp_path: Path) -> None:
    clip = write_clip(tmp_path / "clip.avi", n=4, fps=50.0)
    cam = OpenCVCamera(str(clip), max_failures=1, lockstep=True)
    frame = cam.read(timeout=2.0)
    assert frame.image.shape == (48, 64, 3)
    later = cam.read(timeout=2.0)
    assert later.seq > frame.seq and later.t_capture >= frame.t_capture
    cam.close()


def test_opencv_camera_reports_unopenable_sources(tmp_path: Path) -> None:
    with pytest.raises(CameraUnavailable):
        OpenCVCamera(str(tmp_path / "missing.avi"))


def test_spinnaker_without_sdk_says_what_to_install() -> None:
    with pytest.raises(CameraUnavailable, match="Spinnaker SDK") as info:
        SpinnakerCamera()
    assert "PySpin" in str(info.value) and "spinnaker_python" in str(info.value)


class FakeCapture:
    """cv2.VideoCapture of a V4L2 device: properties kept as set, frames of its exposure."""

    def __init__(self, source: int) -> None:
        self.props = {cv2.CAP_PROP_EXPOSURE: 100.0, cv2.CAP_PROP_FPS: 30.0,
                      cv2.CAP_PROP_AUTO_EXPOSURE: 3.0}  # fmt: skip
        self.threads: set[str] = set()

    def isOpened(self) -> bool:  # noqa: N802 (OpenCV's name)
        return True

    def getBackendName(self) -> str:  # noqa: N802
        return "V4L2"

    def set(self, prop: int, value: float) -> bool:
        self.threads.add(threading.current_thread().name)
        self.props[prop] = value
        return True

    def get(self, prop: int) -> float:
        return self.props.get(prop, 0.0)

    def read(self) -> tuple[bool, np.ndarray]:
        time.sleep(0.005)  # a 200 fps device
        return True, np.full((4, 4, 3), min(255, self.props[cv2.CAP_PROP_EXPOSURE]), np.uint8)

    def release(self) -> None:
        pass


def test_opencv_settings_map_to_v4l2_properties_on_the_capture_thread(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    captures: list[FakeCapture] = []

    def open_fake(source: int) -> FakeCapture:
        captures.append(FakeCapture(source))
        return captures[-1]

    monkeypatch.setattr(cv2, "VideoCapture", open_fake)
    cam = OpenCVCamera(0)
    try:
        assert set(cam.limits()) == {"exposure_ms", "fps", "auto_exposure"}  # no gain in dB
        assert cam.settings() == CameraSettings(exposure_ms=10.0, fps=30.0, auto_exposure=True)
        got = cam.configure(CameraSettings(exposure_ms=5.0, fps=60.0))
        assert got == CameraSettings(exposure_ms=5.0, fps=60.0, auto_exposure=False)
        cap = captures[0]
        assert cap.props[cv2.CAP_PROP_EXPOSURE] == 50.0  # 100 µs units
        assert cap.props[cv2.CAP_PROP_AUTO_EXPOSURE] == 1.0  # a set exposure is manual
        assert cap.threads == {"camera-opencv:0"}  # never the caller's thread
        assert cam.configure(CameraSettings(auto_exposure=True)).auto_exposure is True
        with pytest.raises(UnsupportedSetting, match="gain_db"):
            cam.configure(CameraSettings(gain_db=6.0))
        with pytest.raises(ValueError, match="outside"):
            cam.configure(CameraSettings(fps=1000.0))
    finally:
        cam.close()
    with pytest.raises(DeviceFault, match="closed"):
        cam.configure(CameraSettings(fps=30.0))


def test_files_and_streams_have_no_settings(tmp_path: Path) -> None:
    clip = write_clip(tmp_path / "clip.avi", n=4, fps=50.0)
    for cam in (OpenCVCamera(str(clip), lockstep=True), FileCamera(clip)):
        try:
            assert cam.limits() == {} and cam.settings() == CameraSettings()
            with pytest.raises(UnsupportedSetting, match="does not support exposure_ms"):
                cam.configure(CameraSettings(exposure_ms=1.0))
            assert cam.configure(CameraSettings()) == CameraSettings()  # nothing to change
        finally:
            cam.close()
