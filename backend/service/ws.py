"""``/ws``: read-only live stream (serverInfo, state, lease, telemetry, events, binary frames).

``op: lease`` (``holder``, ``since``) arrives on connect and after every lease change, so a
browser's status bar never waits for a poll.

Clients may send ``{"op": "ping"}`` (answered with ``pong``); operator actions go over REST.
Hygiene, so that no viewer can slow the loop, the E-stop or another client:

* ``Host`` and ``Origin`` are checked before the handshake (:class:`.limits.HostOriginGuard`);
* at most ``ws_max_clients`` connections (more get HTTP 503 at the handshake);
* each client may send ``ws_messages_per_s`` messages per second (bursts of
  ``ws_message_burst``); a faster one is closed with 1008, a message larger than
  ``ws_max_message_bytes`` with 1009.  Parsing a message is bounded (≤ 4 KiB, no recursion);
* a client that takes longer than ``ws_send_timeout_s`` to accept a send is dropped: under
  uvicorn with :class:`AbortableWebSockets` (``parkour serve`` uses it) its TCP connection is
  reset at once, so a peer that stopped reading holds no kernel buffers.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import socket
import struct
import time
from collections.abc import Callable
from typing import Any

from fastapi import APIRouter, WebSocket, WebSocketDisconnect
from starlette.responses import JSONResponse
from uvicorn.protocols.websockets.websockets_sansio_impl import WebSocketsSansIOProtocol

from backend.service.broadcast import ClientMailbox
from backend.service.core import Service
from backend.service.limits import CLOSE_POLICY, TokenBucket
from backend.service.live import lease_message, state_message
from backend.service.protocol import Pong
from backend.settings import Settings

router = APIRouter()
CLOSE_TOO_BIG = 1009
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


def _abort_of(websocket: WebSocket) -> Callable[[], None] | None:
    ext = websocket.scope.get("extensions", {}).get(ABORT_EXTENSION)
    return ext.get("abort") if isinstance(ext, dict) else None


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
    """uvicorn's WebSocket protocol plus an ASGI extension that resets the TCP connection.

    asyncio cannot close a transport whose peer stopped reading (``close()`` waits to flush the
    buffer, forever), and every ASGI send waits for the buffer to drain; so the app calls
    ``scope["extensions"]["parkour.abort"]["abort"]()`` to drop a stalled client.  Pass it as
    ``uvicorn.run(..., ws=AbortableWebSockets)``.
    """

    def handle_connect(self, event: Any) -> None:
        super().handle_connect(event)
        scope = getattr(self, "scope", None)
        if scope is not None:  # the ASGI task starts on the next loop iteration, after this
            scope["extensions"][ABORT_EXTENSION] = {"abort": self.abort_connection}

    def abort_connection(self) -> None:
        """RST, not FIN: the kernel frees the unsent buffer at once."""
        sock = self.transport.get_extra_info("socket")
        if sock is not None:
            with contextlib.suppress(OSError):
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
        self.transport.abort()
