"""``/ws``: read-only live stream (serverInfo, state, lease, telemetry, events, binary frames).

``op: lease`` (``holder``, ``since``) arrives on connect and after every lease change, so a
browser's status bar never waits for a poll.

Clients may send ``{"op": "ping"}`` (answered with ``pong``); operator actions go over REST.
Hygiene, so that no viewer can slow the loop, the E-stop or another client:

* ``Host`` and ``Origin`` are checked before the handshake (:class:`.limits.HostOriginGuard`);
* at most ``ws_max_clients`` connections (more get HTTP 503 at the handshake);
* each client may send ``ws_messages_per_s`` messages per second (bursts of
  ``ws_message_burst``); a faster one is closed with 1008, a message larger than
  ``ws_max_message_bytes`` with 1009.  Parsing a message is bounded (≤ 4 KiB, no recursion).
  Under uvicorn with :class:`AbortableWebSockets`, bytes are budgeted before any parsing
  too, and a flooder's address is barred from ``/ws`` for a while;
* a client that takes longer than ``ws_send_timeout_s`` to accept a send is dropped: under
  uvicorn with :class:`AbortableWebSockets` (``parkour serve`` uses it) its TCP connection is
  reset at once, so a peer that stopped reading holds no kernel buffers.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import socket
import struct
import time
from asyncio import BaseTransport
from collections.abc import Callable
from typing import Any, ClassVar

from fastapi import APIRouter, WebSocket, WebSocketDisconnect
from starlette.responses import JSONResponse
from uvicorn.protocols.websockets.websockets_sansio_impl import WebSocketsSansIOProtocol

from backend.service.broadcast import ClientMailbox
from backend.service.core import Service
from backend.service.limits import CLOSE_POLICY, PenaltyBox, TokenBucket
from backend.service.live import lease_message, state_message
from backend.service.protocol import Pong
from backend.settings import Settings

log = logging.getLogger(__name__)
router = APIRouter()
CLOSE_TOO_BIG = 1009
#: How long a flooder's address may not open ``/ws`` [s].
BAR_S = 10.0
#: How long a barred address's connection is held unanswered before it is reset [s], and
#: how many are held at once.
TARPIT_S = 5.0
TARPIT_MAX = 64
#: How long a close handshake waits for the peer's answer before the connection is cut [s].
CLOSE_TIMEOUT_S = 1.0
#: ASGI scope extension (set by :class:`AbortableWebSockets`): ``{"abort": callable}``.
ABORT_EXTENSION = "parkour.abort"


@router.websocket("/ws")
async def live(websocket: WebSocket) -> None:
    service: Service = websocket.app.state.service
    settings = service.settings
    if not service.broadcaster.admit(settings.ws_max_clients):
        reason = f"{settings.ws_max_clients} live clients already connected; try again later"
        await websocket.send_denial_response(JSONResponse({"detail": reason}, status_code=503))
        return
    try:
        await _serve(websocket, service, settings)
    finally:
        service.broadcaster.leave()


async def _serve(websocket: WebSocket, service: Service, settings: Settings) -> None:
    await websocket.accept()
    lease = service.lease.state
    info = service.server_info()
    first = [
        info.model_dump_json(),
        state_message(service.runner.status).model_dump_json(),
        lease_message(lease.holder, lease.since).model_dump_json(),
    ]
    client = service.broadcaster.register(websocket, first)
    sender = asyncio.create_task(service.broadcaster.serve(client))
    receiver = asyncio.create_task(_receive(websocket, client, settings))
    done, pending = await asyncio.wait({sender, receiver}, return_when=asyncio.FIRST_COMPLETED)
    for task in pending:
        task.cancel()
    stalled = False
    for task in (*done, *pending):
        with contextlib.suppress(BaseException):
            stalled = stalled or isinstance(await _outcome(task), TimeoutError)
    abort = _abort_of(websocket)
    if stalled and abort is not None:
        abort()  # a close frame would queue behind the unread data and never go out
        return
    with contextlib.suppress(Exception):  # a stalled peer must not hang the handler
        await asyncio.wait_for(websocket.close(), settings.ws_send_timeout_s)


async def _outcome(task: asyncio.Task[None]) -> BaseException | None:
    try:
        await task
    except BaseException as exc:
        return exc
    return None


def _abort_of(websocket: WebSocket, what: str = "abort") -> Callable[[], None] | None:
    """The protocol's ``abort`` or ``bar`` (None outside :class:`AbortableWebSockets`)."""
    ext = websocket.scope.get("extensions", {}).get(ABORT_EXTENSION)
    return ext.get(what) if isinstance(ext, dict) else None


async def _receive(websocket: WebSocket, client: ClientMailbox, settings: Settings) -> None:
    limit = settings.ws_max_message_bytes
    bucket = TokenBucket(settings.ws_messages_per_s, settings.ws_message_burst)
    try:
        while True:
            message = await websocket.receive()
            if message["type"] == "websocket.disconnect":
                return
            data = message.get("text") or message.get("bytes") or ""
            if len(data) > limit:
                await websocket.close(CLOSE_TOO_BIG, f"message larger than {limit} bytes")
                return
            if not bucket.take():
                rate = settings.ws_messages_per_s
                bar = _abort_of(websocket, "bar")
                if bar is not None:
                    bar()
                await websocket.close(CLOSE_POLICY, f"more than {rate:g} messages/s")
                return
            if _is_ping(data):
                client.put_text(Pong(op="pong", t=time.time()).model_dump_json())
    except WebSocketDisconnect:
        return


def _is_ping(data: str | bytes) -> bool:
    if not isinstance(data, str) or '"ping"' not in data:
        return False
    try:
        message = json.loads(data)
    except (ValueError, RecursionError):
        return False
    return isinstance(message, dict) and message.get("op") == "ping"


class AbortableWebSockets(WebSocketsSansIOProtocol):
    """uvicorn's WebSocket protocol, hardened for clients that misbehave on the wire.

    * **Reset, not close:** an ASGI extension resets the TCP connection.  asyncio cannot close
      a transport whose peer stopped reading (``close()`` waits to flush the buffer, forever),
      and every ASGI send waits for the buffer to drain; so the app calls
      ``scope["extensions"]["parkour.abort"]["abort"]()`` to drop a stalled client.
    * **A byte budget before parsing:** every byte a client sends, the handshake and control
      frames included, is paid from a token bucket of :attr:`bytes_per_s` (bursts of
      :attr:`byte_burst`) *before* the frame parser sees it.  A client over budget is reset
      at once, so a flood of tiny frames (WebSocket pings, which uvicorn answers itself,
      never reach the app's message limit) cannot keep the event loop, and with it the
      E-stop's HTTP request, busy.
    * **A penalty box:** a client reset for flooding, or closed by the app with 1008, may not
      open ``/ws`` again from its address for :data:`BAR_S` seconds.  Its reconnections get
      no answer: they are held unread for :data:`TARPIT_S` seconds, then reset, so a
      flooder that reconnects at once costs the server one connection every few seconds
      instead of a thousand a second (at most :data:`TARPIT_MAX` are held; more are reset).
    * A close handshake the peer does not answer ends after :data:`CLOSE_TIMEOUT_S` (uvicorn
      waits 10 s, reading all the while).

    Pass it as ``uvicorn.run(..., ws=AbortableWebSockets.for_settings(settings))``.
    """

    bytes_per_s: ClassVar[float] = 5 * 4096.0
    byte_burst: ClassVar[float] = 20 * 4096.0
    penalty: ClassVar[PenaltyBox] = PenaltyBox()
    tarpitted: ClassVar[int] = 0  # connections held unanswered now

    @classmethod
    def for_settings(cls, settings: Settings) -> type[AbortableWebSockets]:
        """The protocol with a byte budget of ``ws_messages_per_s`` × ``ws_max_message_bytes``
        [bytes/s] (bursts of ``ws_message_burst`` × ``ws_max_message_bytes``) and a penalty
        box of its own."""
        limits = {
            "bytes_per_s": settings.ws_messages_per_s * settings.ws_max_message_bytes,
            "byte_burst": float(settings.ws_message_burst * settings.ws_max_message_bytes),
            "penalty": PenaltyBox(),
            "tarpitted": 0,
        }
        return type(cls.__name__, (cls,), limits)

    def connection_made(self, transport: BaseTransport) -> None:
        super().connection_made(transport)
        self.close_timeout = CLOSE_TIMEOUT_S
        self._budget = TokenBucket(self.bytes_per_s, self.byte_burst)
        self._address = self.client[0] if self.client else ""
        self._held = False
        if self.penalty.barred(self._address):
            self._tarpit()

    def _tarpit(self) -> None:
        cls = type(self)
        if cls.tarpitted >= TARPIT_MAX:
            self.abort_connection()
            return
        cls.tarpitted += 1
        self._held = True
        self.transport.pause_reading()
        asyncio.get_running_loop().call_later(TARPIT_S, self._release)

    def _release(self) -> None:
        type(self).tarpitted -= 1
        if not self.transport.is_closing():  # the peer may have given up already
            self.abort_connection()

    def data_received(self, data: bytes) -> None:
        if self._held or self.transport.is_closing():
            return
        if not self._budget.take(len(data)):
            self.bar()
            self.abort_connection()
            return
        super().data_received(data)

    def handle_connect(self, event: Any) -> None:
        super().handle_connect(event)
        scope = getattr(self, "scope", None)
        if scope is not None:  # the ASGI task starts on the next loop iteration, after this
            scope["extensions"][ABORT_EXTENSION] = {
                "abort": self.abort_connection,
                "bar": self.bar,
            }

    def bar(self) -> None:
        """Refuse this client's address on ``/ws`` for :data:`BAR_S` seconds."""
        log.warning("/ws: %s flooded; barred for %g s", self._address or "a client", BAR_S)
        self.penalty.bar(self._address, BAR_S)

    def abort_connection(self) -> None:
        """RST, not FIN: the kernel frees the unsent buffer at once."""
        sock = self.transport.get_extra_info("socket")
        if sock is not None:
            with contextlib.suppress(OSError, ValueError):  # ValueError: already closed
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
        self.transport.abort()
