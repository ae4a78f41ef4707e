"""Limits: request body size (413), Host and Origin allow-lists, token buckets for
per-client message rates and failed-auth throttling."""

from __future__ import annotations

import json
import threading
import time
from collections import OrderedDict
from collections.abc import Callable
from typing import Any

from starlette.types import ASGIApp, Message, Receive, Scope, Send


class BodyTooLarge(Exception):
    pass


class BodySizeLimit:
    def __init__(self, app: ASGIApp, max_bytes: int) -> None:
        self.app = app
        self.max_bytes = max_bytes

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        declared = dict(scope.get("headers") or []).get(b"content-length")
        if declared is not None and declared.isdigit() and int(declared) > self.max_bytes:
            await self._reject(send)
            return
        seen = 0
        started = False

        async def limited_receive() -> Message:
            nonlocal seen
            message = await receive()
            seen += len(message.get("body", b""))
            if seen > self.max_bytes:
                raise BodyTooLarge
            return message

        async def tracking_send(message: Message) -> None:
            nonlocal started
            started = started or message["type"] == "http.response.start"
            await send(message)

        try:
            await self.app(scope, limited_receive, tracking_send)
        except BodyTooLarge:
            if not started:
                await self._reject(send)

    async def _reject(self, send: Send) -> None:
        body = json.dumps({"detail": f"request body larger than {self.max_bytes} bytes"}).encode()
        headers: list[Any] = [(b"content-type", b"application/json")]
        await send({"type": "http.response.start", "status": 413, "headers": headers})
        await send({"type": "http.response.body", "body": body})


class TokenBucket:
    """``rate`` tokens per second, at most ``burst`` saved up; :meth:`take` never waits."""

    def __init__(
        self, rate: float, burst: float, clock: Callable[[], float] = time.monotonic
    ) -> None:
        self.rate, self.burst, self.clock = rate, burst, clock
        self.tokens, self.stamp = float(burst), clock()

    def available(self) -> float:
        now = self.clock()
        self.tokens = min(self.burst, self.tokens + (now - self.stamp) * self.rate)
        self.stamp = now
        return self.tokens

    def take(self, n: float = 1.0) -> bool:
        if self.available() < n:
            return False
        self.tokens -= n
        return True


class FailureThrottle:
    """Per-key token buckets for failures (e.g. wrong tokens per client address): a key that
    has spent its burst is throttled until its bucket refills.  Thread-safe, bounded in size."""

    MAX_KEYS = 4096

    def __init__(self, per_minute: float, burst: int | None = None) -> None:
        self.rate = per_minute / 60.0
        self.burst = float(burst if burst is not None else max(1, round(per_minute)))
        self._buckets: OrderedDict[str, TokenBucket] = OrderedDict()
        self._lock = threading.Lock()

    def throttled(self, key: str) -> bool:
        with self._lock:
            bucket = self._buckets.get(key)
            return bucket is not None and bucket.available() < 1.0

    def fail(self, key: str) -> bool:
        """Count one failure; True when this one used up the key's allowance."""
        with self._lock:
            bucket = self._buckets.pop(key, None) or TokenBucket(self.rate, self.burst)
            self._buckets[key] = bucket
            while len(self._buckets) > self.MAX_KEYS:
                self._buckets.popitem(last=False)
            bucket.take()
            return bucket.available() < 1.0


class PenaltyBox:
    """Addresses barred for a while (e.g. a ``/ws`` flooder's, so that reconnecting in a loop
    costs the server nothing).  Thread-safe, bounded in size: the oldest bars go first."""

    MAX_KEYS = 4096

    def __init__(self, clock: Callable[[], float] = time.monotonic) -> None:
        self.clock = clock
        self._until: OrderedDict[str, float] = OrderedDict()
        self._lock = threading.Lock()

    def bar(self, key: str, seconds: float) -> None:
        with self._lock:
            self._until.pop(key, None)
            self._until[key] = self.clock() + seconds
            while len(self._until) > self.MAX_KEYS:
                self._until.popitem(last=False)

    def barred(self, key: str) -> bool:
        with self._lock:
            until = self._until.get(key)
            if until is not None and until <= self.clock():
                del self._until[key]
                until = None
            return until is not None


def host_name(host_header: str) -> str:
    """``Host`` header → lower-case name without port or brackets (``[::1]:80`` → ``::1``)."""
    host = host_header.strip().lower()
    if host.startswith("["):
        return host[1 : host.find("]")] if "]" in host else host
    if host.count(":") == 1:
        host = host.split(":", 1)[0]
    return host.rstrip(".")


class HostOriginGuard:
    """DNS-rebinding and cross-site guard for HTTP and ``/ws``.

    * Every request's ``Host`` must name an allowed host (loopback names by default), else 400.
    * A WebSocket handshake and every state-changing request that carry an ``Origin`` must
      come from this server (``Origin`` = ``http(s)://`` + ``Host``) or a configured CORS
      origin, else 403; ``Origin: null`` (sandboxed frames, ``file:`` pages) is refused.
      Requests without ``Origin`` are not from a browser page and pass.
    """

    SAFE = frozenset({"GET", "HEAD", "OPTIONS"})

    def __init__(self, app: ASGIApp, hosts: list[str], origins: list[str]) -> None:
        self.app = app
        self.any_host = "*" in hosts
        self.hosts = {host_name(h) for h in hosts}
        self.origins = {o.rstrip("/") for o in origins}

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] in ("http", "websocket"):
            refusal = self.refusal(scope)
            if refusal is not None:
                await _refuse(scope, receive, send, *refusal)
                return
        await self.app(scope, receive, send)

    def refusal(self, scope: Scope) -> tuple[int, str] | None:
        headers = dict(scope.get("headers") or [])
        host = headers.get(b"host", b"").decode("latin-1")
        if not self.any_host and host_name(host) not in self.hosts:
            return 400, f"host {host!r} is not served here (PARKOUR_ALLOWED_HOSTS)"
        origin = headers.get(b"origin")
        if origin is None or (scope["type"] == "http" and scope["method"] in self.SAFE):
            return None
        text = origin.decode("latin-1").rstrip("/")
        scheme, _, netloc = text.partition("://")
        same = scheme in ("http", "https") and netloc.lower() == host.lower()
        if text in self.origins or (same and text != "null"):
            return None
        return 403, f"cross-origin request from {text} refused"


async def _refuse(scope: Scope, receive: Receive, send: Send, status: int, reason: str) -> None:
    body = json.dumps({"detail": reason}).encode()
    headers: list[Any] = [(b"content-type", b"application/json")]
    if scope["type"] == "http":
        await send({"type": "http.response.start", "status": status, "headers": headers})
        await send({"type": "http.response.body", "body": body})
        return
    await receive()  # websocket.connect
    if "websocket.http.response" in scope.get("extensions", {}):
        await send({"type": "websocket.http.response.start", "status": status, "headers": headers})
        await send({"type": "websocket.http.response.body", "body": body})
    else:
        await send({"type": "websocket.close", "code": CLOSE_POLICY, "reason": reason})


CLOSE_POLICY = 1008
