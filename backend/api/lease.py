"""The single control lease: one operator controls at a time; a takeover is explicit."""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class LeaseState:
    holder: str | None
    since: float | None  # Unix epoch [s]


class LeaseHeld(Exception):
    """Acquiring a lease another client holds without ``takeover``."""


class ControlLease:
    """Thread-safe holder of the lease; callers log every change."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._state = LeaseState(None, None)

    @property
    def state(self) -> LeaseState:
        return self._state

    def holds(self, client: str) -> bool:
        return self._state.holder == client

    def acquire(self, client: str, takeover: bool = False) -> str | None:
        """Take the lease; returns the previous holder when this was a takeover."""
        with self._lock:
            previous = self._state.holder
            if previous not in (None, client) and not takeover:
                raise LeaseHeld(f"control lease held by {previous}; use takeover=true")
            if previous != client:
                self._state = LeaseState(client, time.time())
            return previous if previous not in (None, client) else None

    def release(self, client: str) -> bool:
        with self._lock:
            if self._state.holder != client:
                return False
            self._state = LeaseState(None, None)
            return True
