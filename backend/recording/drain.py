"""A bounded queue drained by one daemon thread: the hand-off of the run recorders.

``put`` never blocks (a full queue drops the item and counts it in ``dropped``), so the
encoder thread that feeds the video recorder and the frame archive is never slowed by a
slow disk; ``close`` lets the thread finish the queue, then runs ``finish`` on it.
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Callable
from typing import Generic, TypeVar

T = TypeVar("T")


class Drain(Generic[T]):
    """``handle(item)`` for every item put, on the thread ``name``; ``finish()`` at the end."""

    def __init__(
        self, name: str, size: int, handle: Callable[[T], None], finish: Callable[[], None]
    ) -> None:
        self.dropped = 0
        self._queue: queue.Queue[T | None] = queue.Queue(size)
        self._handle, self._finish = handle, finish
        self._thread = threading.Thread(target=self._work, name=name, daemon=True)
        self._thread.start()

    def put(self, item: T) -> None:
        """Queue ``item``; drop it (counted) when the queue is full."""
        try:
            self._queue.put_nowait(item)
        except queue.Full:
            self.dropped += 1

    def close(self, timeout: float = 30.0) -> None:
        """Handle every queued item, run ``finish`` and stop the thread (waits ≤ ``timeout`` s)."""
        self._queue.put(None)
        self._thread.join(timeout=timeout)

    def _work(self) -> None:
        try:
            while (item := self._queue.get()) is not None:
                self._handle(item)
        finally:
            self._finish()
