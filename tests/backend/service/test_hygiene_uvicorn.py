"""A real uvicorn on 127.0.0.1 (``ws=AbortableWebSockets``, as ``parkour serve`` runs it): a
client that stops reading is really gone after the send timeout, and a ping flood is closed
while the E-stop still answers."""

from __future__ import annotations

import asyncio
import contextlib
import json
import socket
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
import websockets
from fastapi import FastAPI

from backend.service import create_app
from backend.service.ws import AbortableWebSockets
from backend.settings import Settings
from hardware.sim.coils import SimCoils
from tests.backend.fakes import make_rig, small_world
from tests.backend.service.support import uvicorn_in_thread

ESTABLISHED_OR_CLOSING = {"01", "04", "05", "06", "08", "09", "0B"}  # /proc/net/tcp states


@pytest.fixture
def server(tmp_path: Path) -> Iterator[tuple[str, FastAPI]]:
    # a 2 s send timeout (the default is 5 s): the same mechanism, 3 s sooner
    settings = Settings(data_dir=tmp_path, frontend_dir=tmp_path / "none", ws_send_timeout_s=2.0)
    app = create_app(settings, make_rig(settings, small_world()))
    ws = {
        "ws": AbortableWebSockets.for_settings(settings),
        "ws_max_size": settings.ws_max_message_bytes,
    }
    with uvicorn_in_thread(app, **ws) as address:
        yield address, app


def server_side_states(server_port: int, client_port: int) -> set[str]:
    """TCP states of the server's end of one connection, from /proc/net/tcp."""
    states = set()
    for line in Path("/proc/net/tcp").read_text().splitlines()[1:]:
        fields = line.split()
        local, remote, state = fields[1], fields[2], fields[3]
        if int(local.split(":")[1], 16) == server_port and int(remote.split(":")[1], 16) == (
            client_port
        ):
            states.add(state)
    return states


def wait_for(condition: object, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():  # type: ignore[operator]
            return True
        time.sleep(0.1)
    return False


def test_a_client_that_stops_reading_is_really_gone(server: tuple[str, FastAPI]) -> None:
    address, app = server
    host, port = address.split(":")
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    sock.connect((host, int(port)))
    key = "dGhlIHNhbXBsZSBub25jZQ=="
    sock.sendall(
        f"GET /ws HTTP/1.1\r\nHost: {address}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
        f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n\r\n".encode()
    )
    assert sock.recv(12) == b"HTTP/1.1 101"  # upgraded; from now on it never reads again
    client_port = sock.getsockname()[1]
    service = app.state.service
    assert wait_for(lambda: len(service.broadcaster.clients) == 1, 30)
    assert server_side_states(int(port), client_port) & ESTABLISHED_OR_CLOSING
    t0 = time.monotonic()
    gone = wait_for(
        lambda: not server_side_states(int(port), client_port) & ESTABLISHED_OR_CLOSING, 30
    )
    assert gone, server_side_states(int(port), client_port)  # the mechanism is 2 s here
    assert time.monotonic() - t0 > 1.0  # it was streaming first, not refused
    assert not service.broadcaster.clients and service.broadcaster.connections == 0
    sock.close()
    r = httpx.get(f"http://{address}/api/state", timeout=10)
    assert r.status_code == 200


def test_a_ping_flood_is_closed_its_address_barred_and_the_estop_still_answers(
    server: tuple[str, FastAPI],
) -> None:
    address, app = server
    stop = threading.Event()
    codes: list[int | None] = []
    refused: list[str] = []

    async def flood() -> None:
        while not stop.is_set():
            uri = f"ws://{address}/ws"
            try:
                async with websockets.connect(uri, max_size=2**24, max_queue=None) as ws:
                    with contextlib.suppress(websockets.ConnectionClosed):
                        while True:
                            await ws.send(json.dumps({"op": "ping"}))
                            # yield to the event loop (no wait): the client reads the server's
                            # close frame at once; the flood is no slower
                            await asyncio.sleep(0)
                    await asyncio.wait_for(ws.wait_closed(), 30)
                    codes.append(ws.close_code)
            except (OSError, EOFError, websockets.exceptions.WebSocketException) as exc:
                refused.append(type(exc).__name__)  # barred: held unanswered, then reset

    flooder = threading.Thread(target=lambda: asyncio.run(flood()), daemon=True)
    flooder.start()
    assert wait_for(lambda: codes and refused, 30)
    t0 = time.monotonic()
    r = httpx.post(f"http://{address}/api/estop", timeout=30)
    answered = time.monotonic() - t0
    stop.set()
    flooder.join(30)
    assert r.status_code == 200 and r.json() == {"estop": True}
    assert answered < 10.0  # was 9-37 s under a flood; generous on a busy 2-core machine
    # the server closed the flooder with 1008 (a client busy writing may see the TCP close
    # before it reads the close frame: 1006); its reconnection got no answer, then a reset
    assert codes[0] in (1008, 1006) and refused
    coils = app.state.service.rig.coils
    assert isinstance(coils, SimCoils) and coils.last_command.is_off
