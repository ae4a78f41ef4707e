"""The single control lease: one operator controls at a time; a takeover is explicit.

Watchers (e.g. :meth:`backend.service.live.LiveHub.on_lease`, which pushes ``op: lease`` to every
browser) are called after each change (taken, released, taken over), outside the lock.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

LeaseWatcher = Callable[[str | None, float | None], None]  # (holder, since [epoch s])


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
        self._watchers: list[LeaseWatcher] = []

    @property
    def state(self) -> LeaseState:
        return self._state

    def watch(self, watcher: LeaseWatcher) -> None:
        """Call ``watcher(holder, since)`` after every change (idempotent per watcher)."""
        with self._lock:
            if watcher not in self._watchers:
                self._watchers.append(watcher)

    def holds(self, client: str) -> bool:
        return self._state.holder == client

    def acquire(self, client: str, takeover: bool = False) -> str | None:
        """Take the lease; returns the previous holder when this was a takeover."""
        with self._lock:
            previous = self._state.holder
            if previous not in (None, client) and not takeover:
                raise LeaseHeld(f"control lease held by {previous}; use takeover=true")
            changed = previous != client
            if changed:
                self._state = LeaseState(client, time.time())
        if changed:
            self._notify()
        return previous if previous not in (None, client) else None

    def release(self, client: str) -> bool:
        with self._lock:
            if self._state.holder != client:
                return False
            self._state = LeaseState(None, None)
        self._notify()
        return True

    def _notify(self) -> None:
        state = self._state
        for watcher in list(self._watchers):
            watcher(state.holder, state.since)
