"""Shared capture thread for real cameras: own thread, latest frame wins, frame timeout.

A subclass opens its device and implements :meth:`CaptureCamera._grab`, which returns one
(image, t_capture) pair, ``None`` for "no frame this time", or raises :class:`EndOfStream`.
:meth:`CaptureCamera.read` returns the newest frame not yet returned, dropping older ones; it
raises :class:`CameraTimeout` when none arrives in time, and :class:`DeviceFault` once the
capture thread has failed.
"""

from __future__ import annotations

import threading
import time
from abc import ABC, abstractmethod
from concurrent.futures import Future

import cv2
import numpy as np
from numpy.typing import NDArray

from hardware.camera_settings import NoSettings, check_change
from hardware.protocols import CameraSettings, CameraTimeout, DeviceFault, Frame

Grab = tuple[NDArray[np.uint8], float]


class EndOfStream(CameraTimeout):
    """A finite source (a recorded clip) has delivered its last frame."""


class CameraUnavailable(DeviceFault):
    """The camera or its SDK cannot be opened."""


def as_bgr(image: NDArray[np.uint8]) -> NDArray[np.uint8]:
    """Gray (H, W) or (H, W, 1) and BGRA images → contiguous BGR uint8 (H, W, 3)."""
    out: NDArray[np.generic] = image
    if image.ndim == 2 or image.shape[2] == 1:
        out = np.asarray(cv2.cvtColor(image, cv2.COLOR_GRAY2BGR))
    elif image.shape[2] == 4:
        out = np.asarray(cv2.cvtColor(image, cv2.COLOR_BGRA2BGR))
    return np.ascontiguousarray(out, dtype=np.uint8)


class CaptureCamera(NoSettings, ABC):
    """Base of the threaded cameras (implements :class:`hardware.protocols.Camera`).

    ``lockstep=True`` makes the thread wait until each frame was read before grabbing the next
    (replay "as fast as possible" without dropping frames).

    Settings: a subclass that has some overrides :meth:`limits`, :meth:`_apply_settings` and
    :meth:`_read_settings`; :meth:`configure` checks a change, then hands it to the capture
    thread (drivers are not thread-safe) and waits for it there, at most ``SETTINGS_WAIT_S``.
    """

    SETTINGS_WAIT_S = 2.0

    def __init__(self, name: str, lockstep: bool = False) -> None:
        self._name = name
        self._lockstep = lockstep
        self._cond = threading.Condition()
        self._latest: Frame | None = None
        self._delivered = -1
        self._seq = 0
        self._error: BaseException | None = None
        self._finished = False
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name=f"camera-{name}", daemon=True)
        self._pending: list[tuple[CameraSettings, Future[CameraSettings]]] = []
        self._current = CameraSettings()

    def _start(self) -> None:
        self._thread.start()

    @abstractmethod
    def _grab(self) -> Grab | None: ...

    def _release(self) -> None:  # noqa: B027 (optional hook, not abstract)
        """Free the device (runs on the capture thread when it ends)."""

    @property
    def frames_captured(self) -> int:
        return self._seq

    def settings(self) -> CameraSettings:
        return self._current

    def configure(self, change: CameraSettings) -> CameraSettings:
        check_change(change, self.limits(), self._name)
        if not change.given():
            return self._current
        done: Future[CameraSettings] = Future()
        with self._cond:
            if self._stop.is_set() or not self._thread.is_alive():
                raise DeviceFault(f"{self._name}: camera closed")
            self._pending.append((change, done))
        try:
            return done.result(self.SETTINGS_WAIT_S)
        except TimeoutError as exc:
            raise DeviceFault(f"{self._name}: settings not applied within "
                              f"{self.SETTINGS_WAIT_S} s") from exc  # fmt: skip

    def _apply_settings(self, change: CameraSettings) -> None:  # noqa: B027 (optional hook)
        """Set ``change`` on the device (capture thread only)."""

    def _read_settings(self) -> CameraSettings:
        """The device's settings as it reports them (capture thread only)."""
        return CameraSettings()

    def _settle(self) -> None:
        """Apply the queued changes (capture thread), each answered with the read-back."""
        with self._cond:
            pending, self._pending = self._pending, []
        for change, done in pending:
            try:
                self._apply_settings(change)
                self._current = self._read_settings()
                done.set_result(self._current)
            except Exception as exc:  # the driver refused it: the caller hears why
                done.set_exception(exc)

    def read(self, timeout: float) -> Frame:
        """Newest unseen frame; CameraTimeout after ``timeout`` [s] without one."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while True:
                if self._stop.is_set():
                    raise DeviceFault(f"{self._name}: camera closed")
                latest = self._latest
                if latest is not None and latest.seq > self._delivered:
                    self._delivered = latest.seq
                    self._cond.notify_all()
                    return latest
                if self._error is not None:
                    raise DeviceFault(f"{self._name}: {self._error}") from self._error
                if self._finished:
                    raise EndOfStream(f"{self._name}: end of stream")
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise CameraTimeout(f"{self._name}: no frame within {timeout:.3f} s")
                self._cond.wait(remaining)

    def close(self) -> None:
        self._stop.set()
        with self._cond:
            self._cond.notify_all()
        if self._thread.is_alive() and self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)

    def _loop(self) -> None:
        try:
            self._current = self._read_settings()
            while not self._stop.is_set():
                if self._pending:
                    self._settle()
                got = self._grab()
                if got is not None and not self._stop.is_set():
                    self._publish(*got)
        except EndOfStream:
            self._finished = True
        except Exception as exc:  # reported to the reader as DeviceFault
            self._error = exc
        finally:
            try:
                self._release()
            finally:
                with self._cond:
                    pending, self._pending = self._pending, []
                    self._cond.notify_all()
                for _, done in pending:
                    done.set_exception(DeviceFault(f"{self._name}: camera closed"))

    def _publish(self, image: NDArray[np.uint8], t_capture: float) -> None:
        with self._cond:
            if self._lockstep:
                self._cond.wait_for(
                    lambda: (
                        self._latest is None
                        or self._delivered >= self._latest.seq
                        or self._stop.is_set()
                    )
                )
            self._latest = Frame(as_bgr(image), t_capture, self._seq)
            self._seq += 1
            self._cond.notify_all()
