"""The single control lease: one operator controls at a time; a takeover is explicit.

The lease has a TTL: every request the holder makes with control (and ``POST /api/lease``, the
heartbeat) renews it.  :class:`LeaseWatchdog`, a thread of its own so a busy event loop cannot
delay it, expires a holder silent for ``ttl_s`` and calls ``on_expire(holder, silent_s)`` (the
app pauses a running run there, coils at zero, and logs why).

Watchers (e.g. :meth:`backend.service.live.LiveHub.on_lease`, which pushes ``op: lease`` to every
browser) are called with the new :class:`LeaseState` after each change (taken, released, taken
over, expired), outside the lock.  A takeover keeps who was displaced and the taker's reason
with the lease, so the displaced operator's browser can say who took control and why.

The lease lives in memory only: a restarted service starts with it free, so control never
passes to a tab that may be gone (:mod:`backend.service.operator_state` restores the rest).
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

log = logging.getLogger(__name__)
LeaseWatcher = Callable[["LeaseState"], None]
ExpiryHandler = Callable[[str, float], None]  # (expired holder, silent for [s])


@dataclass(frozen=True, slots=True)
class LeaseState:
    """The holder (None: free), since when [epoch s], whom a takeover displaced and the
    reason the holder gave (both None unless given)."""

    holder: str | None
    since: float | None  # Unix epoch [s]
    previous: str | None = None
    reason: str | None = None


class LeaseHeld(Exception):
    """Acquiring a lease another client holds without ``takeover``."""


class ControlLease:
    """Thread-safe holder of the lease; callers log every change."""

    def __init__(self, ttl_s: float = 10.0, clock: Callable[[], float] = time.monotonic) -> None:
        self.ttl_s = ttl_s
        self._clock = clock
        self._lock = threading.Lock()
        self._state = LeaseState(None, None)
        self._seen = 0.0  # monotonic [s] of the holder's last heartbeat
        self._watchers: list[LeaseWatcher] = []

    @property
    def state(self) -> LeaseState:
        return self._state

    def watch(self, watcher: LeaseWatcher) -> None:
        """Call ``watcher(state)`` after every change (idempotent per watcher)."""
        with self._lock:
            if watcher not in self._watchers:
                self._watchers.append(watcher)

    def holds(self, client: str) -> bool:
        return self._state.holder == client

    def touch(self, client: str) -> bool:
        """Heartbeat: renew the TTL if ``client`` holds the lease."""
        with self._lock:
            if self._state.holder != client:
                return False
            self._seen = self._clock()
            return True

    def expires_in(self) -> float | None:
        """Seconds until a silent holder loses the lease (None when free)."""
        if self._state.holder is None:
            return None
        return max(0.0, self._seen + self.ttl_s - self._clock())

    def acquire(self, client: str, takeover: bool = False, reason: str | None = None) -> str | None:
        """Take (or renew) the lease, ``reason`` kept with it when it changes hands; returns
        the previous holder when this was a takeover."""
        with self._lock:
            previous = self._state.holder
            if previous not in (None, client) and not takeover:
                raise LeaseHeld(f"control lease held by {previous}; use takeover=true")
            changed = previous != client
            if changed:
                self._state = LeaseState(client, time.time(), previous, reason)
            self._seen = self._clock()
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

    def expire(self) -> tuple[str, float] | None:
        """Free the lease if its holder has been silent for ``ttl_s``: (holder, silent [s])."""
        with self._lock:
            holder, silent = self._state.holder, self._clock() - self._seen
            if holder is None or silent < self.ttl_s:
                return None
            self._state = LeaseState(None, None)
        self._notify()
        return holder, silent

    def _notify(self) -> None:
        state = self._state
        for watcher in list(self._watchers):
            watcher(state)


class LeaseWatchdog:
    """Checks the lease a few times per TTL on its own thread and expires a silent holder."""

    def __init__(self, lease: ControlLease, on_expire: ExpiryHandler) -> None:
        self.lease = lease
        self.on_expire = on_expire
        self.period_s = min(0.5, lease.ttl_s / 4)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._work, name="lease-watchdog", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)

    def _work(self) -> None:
        while not self._stop.wait(self.period_s):
            expired = self.lease.expire()
            if expired is None:
                continue
            try:
                self.on_expire(*expired)
            except Exception:  # the watchdog must outlive a failing handler
                log.exception("lease expiry of %s not fully handled", expired[0])
