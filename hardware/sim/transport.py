"""The transport perturbations of the hard-camera suite (:mod:`hardware.sim.perturb`): dropped
frames and latency between the sensor and the loop.

:class:`FrameLink` is pushed one captured frame per camera period and hands back the frame the
loop receives in that period: the one captured ``latency`` periods earlier, or None when that
one was dropped (or none has come through the delay yet).  A dropped frame's sequence number
is never delivered, so the perceiver sees the gap (docs/architecture.md: trackers count camera
frames).
"""

from __future__ import annotations

from collections import deque
from typing import Generic, TypeVar

from hardware.sim.perturb import Perturbations

T = TypeVar("T")

__all__ = ["FrameLink"]


class FrameLink(Generic[T]):
    """Delays captured items by ``perturb.latency`` frames and loses ``perturb.drop`` of them."""

    def __init__(self, perturb: Perturbations) -> None:
        self.perturb = perturb
        self._queue: deque[tuple[int, T]] = deque()

    def push(self, frame: int, item: T) -> T | None:
        """Capture ``item`` as camera frame ``frame``; return what arrives now, if anything."""
        self._queue.append((frame, item))
        if len(self._queue) <= self.perturb.latency:
            return None
        captured, out = self._queue.popleft()
        return None if self.perturb.dropped(captured) else out
