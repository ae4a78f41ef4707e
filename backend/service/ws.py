"""``/ws``: read-only live stream (serverInfo, state, lease, telemetry, events, binary frames).

``op: lease`` (``holder``, ``since``) arrives on connect and after every lease change, so a
browser's status bar never waits for a poll.

Clients may send ``{"op": "ping"}`` (answered with ``pong``); operator actions go over REST.
A message larger than ``ws_max_message_bytes`` closes the connection with code 1009.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import time

from fastapi import APIRouter, WebSocket, WebSocketDisconnect

from backend.service.broadcast import ClientMailbox
from backend.service.core import Service
from backend.service.live import lease_message
from backend.settings import Settings

router = APIRouter()
CLOSE_TOO_BIG = 1009


@router.websocket("/ws")
async def live(websocket: WebSocket) -> None:
    service: Service = websocket.app.state.service
    await websocket.accept()
    lease = service.lease.state
    first = [
        json.dumps(service.server_info()),
        json.dumps({"op": "state", "t": time.time(), **service.runner.status.to_dict()}),
        json.dumps(lease_message(lease.holder, lease.since)),
    ]
    client = service.broadcaster.register(websocket, first)
    sender = asyncio.create_task(service.broadcaster.serve(client))
    receiver = asyncio.create_task(_receive(websocket, client, service.settings))
    done, pending = await asyncio.wait({sender, receiver}, return_when=asyncio.FIRST_COMPLETED)
    for task in pending:
        task.cancel()
    for task in (*done, *pending):
        with contextlib.suppress(BaseException):
            await task
    with contextlib.suppress(Exception):  # a stalled peer must not hang the handler
        await asyncio.wait_for(websocket.close(), service.settings.ws_send_timeout_s)


async def _receive(websocket: WebSocket, client: ClientMailbox, settings: Settings) -> None:
    limit = settings.ws_max_message_bytes
    try:
        while True:
            message = await websocket.receive()
            if message["type"] == "websocket.disconnect":
                return
            data = message.get("text") or message.get("bytes") or ""
            if len(data) > limit:
                await websocket.close(CLOSE_TOO_BIG, f"message larger than {limit} bytes")
                return
            if _is_ping(data):
                client.put_text(json.dumps({"op": "pong", "t": time.time()}))
    except WebSocketDisconnect:
        return


def _is_ping(data: str | bytes) -> bool:
    if not isinstance(data, str):
        return False
    try:
        return bool(json.loads(data).get("op") == "ping")
    except (ValueError, AttributeError):
        return False
