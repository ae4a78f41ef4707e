"""``SpinnakerCamera``: FLIR cameras (e.g. the paper's BFS-U3-50S5C-C) through PySpin.

PySpin is imported lazily, so the rest of the package works without the SDK.  The camera runs
in continuous acquisition with the "newest only" buffer policy; colour frames are BGR8.
"""

from __future__ import annotations

import importlib
import time
from collections.abc import Mapping
from types import ModuleType
from typing import Any

import cv2

from hardware.cameras.base import CameraUnavailable, CaptureCamera, Grab
from hardware.protocols import CameraSettings, SettingName, SettingRange

INSTALL_HINT = (
    "PySpin is not installed. Install the FLIR Spinnaker SDK for your OS "
    "(https://www.teledynevisionsolutions.com/products/spinnaker-sdk/) and then its Python "
    "wheel for this interpreter: `pip install spinnaker_python-<version>-cp3XX-<platform>.whl` "
    "(shipped with the SDK download)."
)


def import_pyspin() -> ModuleType:
    """The PySpin module, or CameraUnavailable with what to install."""
    try:
        return importlib.import_module("PySpin")
    except ImportError as exc:
        raise CameraUnavailable(INSTALL_HINT) from exc


class SpinnakerCamera(CaptureCamera):
    """``serial`` selects a camera by serial number, else ``index``; exposure [µs], gain [dB].

    Settings map to GenICam nodes, with the ranges the camera reports: exposure [ms] to
    ``ExposureTime`` [µs] (``ExposureAuto`` off), gain [dB] to ``Gain`` (``GainAuto`` off),
    the frame rate [Hz] to ``AcquisitionFrameRate`` (enabled), auto-exposure to
    ``ExposureAuto`` Continuous or Off."""

    def __init__(
        self,
        serial: str | None = None,
        index: int = 0,
        exposure_us: float | None = None,
        gain_db: float | None = None,
        grab_timeout_ms: int = 1000,
    ) -> None:
        super().__init__(f"spinnaker:{serial or index}")
        self._spin = import_pyspin()
        self._system: Any = self._spin.System.GetInstance()
        self._cams: Any = self._system.GetCameras()
        self._cam: Any = None
        try:
            self._cam = self._select(serial, index)
            self._cam.Init()
            self._configure(exposure_us, gain_db)
            self._cam.BeginAcquisition()
        except Exception as exc:
            self._release()
            raise CameraUnavailable(f"Spinnaker camera {serial or index}: {exc}") from exc
        self._timeout_ms = grab_timeout_ms
        self._limits = self._node_limits()
        self._start()

    def _node_limits(self) -> dict[SettingName, SettingRange]:
        cam = self._cam
        limits: dict[SettingName, SettingRange] = {"auto_exposure": SettingRange(0.0, 1.0)}
        nodes: tuple[tuple[SettingName, Any, float], ...] = (
            ("exposure_ms", cam.ExposureTime, 1e-3),
            ("gain_db", cam.Gain, 1.0),
            ("fps", cam.AcquisitionFrameRate, 1.0),
        )
        for name, node, scale in nodes:
            limits[name] = SettingRange(node.GetMin() * scale, node.GetMax() * scale)
        return limits

    def limits(self) -> Mapping[SettingName, SettingRange]:
        return self._limits

    def _apply_settings(self, change: CameraSettings) -> None:
        spin, cam = self._spin, self._cam
        if change.auto_exposure is not None:
            auto = spin.ExposureAuto_Continuous if change.auto_exposure else spin.ExposureAuto_Off
            cam.ExposureAuto.SetValue(auto)
        if change.exposure_ms is not None:
            cam.ExposureAuto.SetValue(spin.ExposureAuto_Off)
            cam.ExposureTime.SetValue(change.exposure_ms * 1e3)
        if change.gain_db is not None:
            cam.GainAuto.SetValue(spin.GainAuto_Off)
            cam.Gain.SetValue(change.gain_db)
        if change.fps is not None:
            cam.AcquisitionFrameRateEnable.SetValue(True)
            cam.AcquisitionFrameRate.SetValue(change.fps)

    def _read_settings(self) -> CameraSettings:
        spin, cam = self._spin, self._cam
        return CameraSettings(
            exposure_ms=cam.ExposureTime.GetValue() * 1e-3,
            gain_db=cam.Gain.GetValue(),
            fps=cam.AcquisitionFrameRate.GetValue(),
            auto_exposure=cam.ExposureAuto.GetValue() != spin.ExposureAuto_Off,
        )

    def _select(self, serial: str | None, index: int) -> Any:
        count = self._cams.GetSize()
        if count == 0:
            raise CameraUnavailable("no FLIR camera found by the Spinnaker SDK")
        cam = self._cams.GetBySerial(serial) if serial else self._cams.GetByIndex(index)
        if cam is None or (hasattr(cam, "IsValid") and not cam.IsValid()):
            raise CameraUnavailable(f"camera {serial or index} not among {count} cameras")
        return cam

    def _configure(self, exposure_us: float | None, gain_db: float | None) -> None:
        spin, cam = self._spin, self._cam
        cam.AcquisitionMode.SetValue(spin.AcquisitionMode_Continuous)
        cam.TLStream.StreamBufferHandlingMode.SetValue(spin.StreamBufferHandlingMode_NewestOnly)
        cam.PixelFormat.SetValue(spin.PixelFormat_BGR8)
        if exposure_us is not None:
            cam.ExposureAuto.SetValue(spin.ExposureAuto_Off)
            cam.ExposureTime.SetValue(float(exposure_us))
        if gain_db is not None:
            cam.GainAuto.SetValue(spin.GainAuto_Off)
            cam.Gain.SetValue(float(gain_db))

    def _grab(self) -> Grab | None:
        try:
            image = self._cam.GetNextImage(self._timeout_ms)
        except self._spin.SpinnakerException as exc:
            if "timeout" in str(exc).lower():
                return None  # read() turns a silent camera into CameraTimeout
            raise
        t_capture = time.monotonic()
        try:
            if image.IsIncomplete():
                return None
            array = image.GetNDArray().copy()
        finally:
            image.Release()
        if array.ndim == 2:
            array = cv2.cvtColor(array, cv2.COLOR_GRAY2BGR)
        return array, t_capture

    def _release(self) -> None:
        cam, self._cam = self._cam, None
        if cam is not None:
            for step in ("EndAcquisition", "DeInit"):
                try:
                    getattr(cam, step)()
                except Exception:  # not acquiring / not initialised: nothing to undo
                    continue
            del cam
        if self._cams is not None:
            self._cams.Clear()
            self._cams = None
        if self._system is not None:
            self._system.ReleaseInstance()
            self._system = None
