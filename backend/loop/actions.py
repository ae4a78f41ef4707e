"""Operator actions for the runner: queued from any thread, run on the worker between cycles.

Each action is a callable whose result (or exception) goes to the caller's ``Future``, so the
pipeline is never touched concurrently and a failing action never stops the loop.
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Callable
from concurrent.futures import Future
from typing import Any, TypeVar

from backend.loop.status import ActionRejected

T = TypeVar("T")
SHUTTING_DOWN = "the runner is shutting down"


class ActionQueue:
    """A FIFO of (action, future) pairs; refuses new actions once ``closed`` is set."""

    def __init__(self, closed: threading.Event) -> None:
        self._closed = closed
        self._queue: queue.SimpleQueue[tuple[Callable[[], Any], Future[Any]]] = queue.SimpleQueue()

    def submit(self, action: Callable[[], T]) -> Future[T]:
        """Queue ``action``; rejected at once while shutting down."""
        fut: Future[T] = Future()
        if self._closed.is_set():
            fut.set_exception(ActionRejected(SHUTTING_DOWN))
        else:
            self._queue.put((action, fut))
        return fut

    def _pop(self) -> tuple[Callable[[], Any], Future[Any]] | None:
        try:
            return self._queue.get_nowait()
        except queue.Empty:
            return None

    def run_pending(self) -> None:
        """Run every queued action (worker thread); errors go to the callers' futures."""
        while (item := self._pop()) is not None:
            action, fut = item
            if not fut.set_running_or_notify_cancel():
                continue
            try:
                fut.set_result(action())
            except Exception as exc:  # reported to the caller, the loop goes on
                fut.set_exception(exc)

    def reject_pending(self) -> None:
        """Fail every queued action with :class:`ActionRejected` (at shutdown)."""
        while (item := self._pop()) is not None:
            if item[1].set_running_or_notify_cancel():  # a cancelled future takes no result
                item[1].set_exception(ActionRejected(SHUTTING_DOWN))
