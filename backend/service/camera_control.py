"""Camera settings from the dashboard (issue #17): the newest frame's brightness, and a one-shot
auto-exposure that works on any camera with an exposure setting.

The auto-exposure is GenICam's ``ExposureAuto = Once`` done in software: it reads the mean
gray level of frames taken after each change (never the loop's own reads: it waits on the
frames the runner hands the service), scales the exposure by target / mean, and stops within
:data:`AUTO_TOLERANCE` of :data:`AUTO_TARGET_LEVEL`, at a limit of the exposure, or after
:data:`AUTO_MAX_STEPS`.  It runs on a worker thread, never on the event loop or the frame path.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import cv2
import numpy as np

from hardware.protocols import CameraControls, CameraSettings, Frame, UnsupportedSetting

#: Mean gray level the auto-exposure aims at: three quarters of full scale, which leaves the
#: cells' bright halos and the bead's silica half headroom below saturation.
AUTO_TARGET_LEVEL = 190.0
AUTO_TOLERANCE = 0.03  # relative to the target
AUTO_MAX_STEPS = 10
SATURATED = 250  # a gray level at or above this is counted as clipped
SETTLE_FRAMES = 2  # frames after a change before one is measured (one may be in flight)
STATS_STRIDE = 4  # every 4th pixel in each direction: 1/16 of the frame, ~0.2 ms at 2000²


@dataclass(frozen=True, slots=True)
class FrameLevels:
    """A frame's brightness: sequence number, mean gray level (0–255) and the fraction of
    pixels at or above :data:`SATURATED`."""

    seq: int
    mean: float
    saturated: float


def frame_levels(frame: Frame) -> FrameLevels:
    """:class:`FrameLevels` of ``frame``, from a strided sample of its gray image."""
    sample = np.ascontiguousarray(frame.image[::STATS_STRIDE, ::STATS_STRIDE])
    gray = cv2.cvtColor(sample, cv2.COLOR_BGR2GRAY)
    return FrameLevels(frame.seq, float(gray.mean()), float((gray >= SATURATED).mean()))


class FrameWatch:
    """The newest frame the runner handed the service, and a wait for a newer one."""

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self._frame: Frame | None = None

    @property
    def latest(self) -> Frame | None:
        return self._frame

    def publish(self, frame: Frame) -> None:
        """From the worker thread, once per frame (a reference swap and a notify)."""
        with self._cond:
            self._frame = frame
            self._cond.notify_all()

    def after(self, seq: int, timeout_s: float) -> Frame | None:
        """The first frame newer than ``seq``, or None after ``timeout_s`` [s]."""
        with self._cond:
            ok = self._cond.wait_for(
                lambda: self._frame is not None and self._frame.seq > seq, timeout_s
            )
            return self._frame if ok else None


@dataclass(frozen=True, slots=True)
class AutoExposure:
    """What the one-shot auto-exposure did: the exposure it left [ms], the mean level it
    measured there, its target, the steps taken, and whether it reached the target
    (``stopped_by``: "target", "limit" or "steps")."""

    exposure_ms: float
    mean: float
    target: float
    steps: int
    stopped_by: str

    @property
    def converged(self) -> bool:
        return self.stopped_by == "target"


class NoFrames(RuntimeError):
    """The camera sent no frame while the auto-exposure waited for one."""


def auto_expose(
    camera: CameraControls,
    watch: FrameWatch,
    target: float = AUTO_TARGET_LEVEL,
    frame_timeout_s: float = 2.0,
) -> AutoExposure:
    """Adjust the exposure until the mean gray level is within tolerance of ``target``."""
    bounds = camera.limits().get("exposure_ms")
    if bounds is None:
        raise UnsupportedSetting("this camera has no exposure setting to adjust")
    if camera.settings().auto_exposure:
        camera.configure(CameraSettings(auto_exposure=False))
    exposure = camera.settings().exposure_ms or bounds.maximum
    seen = watch.latest.seq if watch.latest is not None else -1
    levels = _measure(watch, seen, frame_timeout_s)
    for step in range(1, AUTO_MAX_STEPS + 1):
        if abs(levels.mean - target) <= AUTO_TOLERANCE * target:
            return AutoExposure(exposure, levels.mean, target, step - 1, "target")
        # clipped: the mean understates the light, so at most halve; black: at most ×4
        ratio = 0.5 if levels.saturated > 0.5 else min(4.0, target / max(levels.mean, 1.0))
        wanted = min(bounds.maximum, max(bounds.minimum, exposure * ratio))
        if wanted == exposure:
            return AutoExposure(exposure, levels.mean, target, step - 1, "limit")
        exposure = camera.configure(CameraSettings(exposure_ms=wanted)).exposure_ms or wanted
        mark = watch.latest.seq if watch.latest is not None else levels.seq
        levels = _measure(watch, mark + SETTLE_FRAMES - 1, frame_timeout_s)
    return AutoExposure(exposure, levels.mean, target, AUTO_MAX_STEPS, "steps")


def _measure(watch: FrameWatch, seq: int, timeout_s: float) -> FrameLevels:
    frame = watch.after(seq, timeout_s)
    if frame is None:
        raise NoFrames(f"no camera frame within {timeout_s} s")
    return frame_levels(frame)
