"""Coil-driver events: every fault, clamp and (re)connection becomes a :class:`CoilEvent`.

The backend subscribes with a callable; listeners run on the driver's I/O thread, so they must
be quick (hand over to asyncio with ``loop.call_soon_threadsafe``).
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Protocol

from hardware.coils.wire import FaultCode

log = logging.getLogger(__name__)


class EventKind(StrEnum):
    CONNECTED = "connected"
    DISCONNECTED = "disconnected"
    CONNECT_FAILED = "connect_failed"
    FIRMWARE_FAULT = "firmware_fault"
    CLAMPED = "clamped"
    ZEROED = "zeroed"
    ZERO_FAILED = "zero_failed"
    COMMAND_FAILED = "command_failed"
    ESTOP = "estop"


FAULT_KINDS = frozenset(
    {EventKind.DISCONNECTED, EventKind.CONNECT_FAILED, EventKind.FIRMWARE_FAULT,
     EventKind.ZERO_FAILED, EventKind.COMMAND_FAILED, EventKind.ESTOP}
)  # fmt: skip


@dataclass(frozen=True, slots=True)
class CoilEvent:
    """What happened, a one-line message, the firmware fault code if any, monotonic time [s]."""

    kind: EventKind
    message: str
    fault: FaultCode | None = None
    t: float = field(default_factory=time.monotonic)

    @property
    def is_fault(self) -> bool:
        return self.kind in FAULT_KINDS


class CoilEventListener(Protocol):
    def __call__(self, event: CoilEvent) -> None: ...


class EventHub:
    """Fan-out to listeners plus a short history (for ``parkour rig check`` and tests)."""

    def __init__(self, history: int = 200) -> None:
        self._listeners: list[CoilEventListener] = []
        self._lock = threading.Lock()
        self.history: deque[CoilEvent] = deque(maxlen=history)

    def subscribe(self, listener: CoilEventListener) -> Callable[[], None]:
        """Register ``listener``; returns a function that unsubscribes it."""
        with self._lock:
            self._listeners.append(listener)

        def unsubscribe() -> None:
            with self._lock:
                if listener in self._listeners:
                    self._listeners.remove(listener)

        return unsubscribe

    def emit(self, kind: EventKind, message: str, fault: FaultCode | None = None) -> None:
        event = CoilEvent(kind, message, fault)
        level = logging.WARNING if event.is_fault else logging.INFO
        log.log(level, "coils: %s: %s", kind.value, message)
        with self._lock:
            self.history.append(event)
            listeners = list(self._listeners)
        for listener in listeners:
            try:
                listener(event)
            except Exception:  # a broken listener must never break the safety path
                log.exception("coil event listener failed")
