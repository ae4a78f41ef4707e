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

import cv2
import numpy as np
from numpy.typing import NDArray

from hardware.protocols import CameraTimeout, DeviceFault, Frame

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


class CaptureCamera(ABC):
    """Base of the threaded cameras (implements :class:`hardware.protocols.Camera`).

    ``lockstep=True`` makes the thread wait until each frame was read before grabbing the next
    (replay "as fast as possible" without dropping frames).
    """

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

    def _start(self) -> None:
        self._thread.start()

    @abstractmethod
    def _grab(self) -> Grab | None: ...

    def _release(self) -> None:  # noqa: B027 (optional hook, not abstract)
        """Free the device (runs on the capture thread when it ends)."""

    @property
    def frames_captured(self) -> int:
        return self._seq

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
            while not self._stop.is_set():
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
                    self._cond.notify_all()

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
