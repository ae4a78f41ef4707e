"""A real uvicorn on 127.0.0.1 with ``websockets`` clients: a stalled client must not starve
the others or slow the loop."""

from __future__ import annotations

import asyncio
import json
import socket
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
import websockets

from backend.service import create_app
from backend.service.broadcast import FRAME_HEADER
from backend.settings import Settings
from tests.backend.fakes import make_rig, small_world
from tests.backend.service.support import uvicorn_in_thread


@pytest.fixture
def server(tmp_path: Path) -> Iterator[tuple[str, object]]:
    settings = Settings(data_dir=tmp_path, frontend_dir=tmp_path / "none", ws_send_timeout_s=1.0)
    app = create_app(settings, make_rig(settings, small_world()))
    with uvicorn_in_thread(app, ws_max_size=4096) as address:
        yield address, app


async def _reader(uri: str, seconds: float, seqs: list[int]) -> None:
    async with websockets.connect(uri, max_size=2**24) as ws:
        assert json.loads(await ws.recv())["op"] == "serverInfo"
        end = time.monotonic() + seconds
        while (left := end - time.monotonic()) > 0:
            try:
                msg = await asyncio.wait_for(ws.recv(), left)
            except TimeoutError:
                break
            if isinstance(msg, bytes):
                seqs.append(FRAME_HEADER.unpack(msg[: FRAME_HEADER.size])[1])


async def _staller(address: str, done: asyncio.Event) -> None:
    """Connects with a tiny receive buffer, then never reads until ``done``: the server's sends
    block."""
    host, port = address.split(":")
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    sock.connect((host, int(port)))
    sock.setblocking(False)
    async with websockets.connect(
        f"ws://{address}/ws", sock=sock, max_queue=1, max_size=2**24, close_timeout=0.2
    ):
        await done.wait()


def test_stalled_client_does_not_starve_others(server: tuple[str, object]) -> None:
    address, app = server
    service = app.state.service  # type: ignore[attr-defined]
    uri = f"ws://{address}/ws"
    window = 4.0
    seqs: list[list[int]] = [[], [], []]
    stalled: list[Any] = []

    async def scenario() -> tuple[int, int]:
        quiet0 = service.hub.encoder.encoded  # the loop's own rate, before the staller
        await asyncio.sleep(window)  # a measuring window, not a wait for an event
        quiet = service.hub.encoder.encoded - quiet0
        done = asyncio.Event()
        stall = asyncio.create_task(_staller(address, done))
        deadline = time.monotonic() + 30  # a busy machine may take a while to connect
        while not service.broadcaster.clients:  # until the staller is registered
            assert time.monotonic() < deadline and not stall.done()
            await asyncio.sleep(0.02)
        stalled.extend(service.broadcaster.clients)
        encoded0 = service.hub.encoder.encoded
        await asyncio.gather(*(_reader(uri, window, s) for s in seqs))
        produced: int = service.hub.encoder.encoded - encoded0
        done.set()
        await stall
        return quiet, produced

    quiet, produced = asyncio.run(scenario())
    # the loop kept its rate: a stalled send would freeze it (a loaded machine slows both
    # windows alike, so the bound is relative; the rate itself is a figure of parkour bench)
    assert produced >= quiet / 2 and produced > 0, (quiet, produced)
    for got in seqs:
        assert len(got) >= 0.9 * produced, (len(got), produced)
        assert got == sorted(got)
    assert len(stalled) == 1 and stalled[0].frames_sent < 0.5 * produced  # it really stalled
    r = httpx.get(f"http://{address}/api/state", timeout=5)
    assert r.status_code == 200 and r.json()["state"] == "idle"


def test_rest_over_real_http_requires_lease(server: tuple[str, object]) -> None:
    address, _ = server
    r = httpx.post(f"http://{address}/api/targets", json={"x": 1, "y": 1}, timeout=5)
    assert r.status_code == 403 and "no control lease" in r.text
