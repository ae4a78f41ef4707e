"""An app on the small sim test world, driven through Starlette's TestClient."""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import uvicorn
from fastapi import FastAPI
from fastapi.testclient import TestClient

from backend.service import create_app
from backend.service.core import Service
from backend.settings import Settings
from tests.backend.fakes import GOAL, START, make_rig

OP = {"X-Client-Id": "op1"}


@contextmanager
def client_for(tmp: Path, **overrides: Any) -> Iterator[TestClient]:
    settings = Settings(data_dir=tmp, frontend_dir=tmp / "frontend", **overrides)
    with TestClient(create_app(settings, make_rig(settings))) as client:
        yield client


def service(client: TestClient) -> Service:
    """The running app's service (rig, store, runner) behind ``client``."""
    app = client.app
    assert isinstance(app, FastAPI)
    svc: Service = app.state.service
    return svc


def auth(token: str, client_id: str = "op1") -> dict[str, str]:
    return {"Authorization": f"Bearer {token}", "X-Client-Id": client_id}


def poll(fn: Callable[[], Any], timeout: float = 15.0) -> Any:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if value := fn():
            return value
        time.sleep(0.05)
    raise AssertionError("timed out")


def arm(client: TestClient, headers: dict[str, str] = OP) -> None:
    assert client.post("/api/lease", json={}, headers=headers).status_code == 200
    robot = {"x": START[0], "y": START[1]}
    assert client.post("/api/robot", json=robot, headers=headers).is_success
    r = client.post("/api/targets", json={"x": GOAL[0], "y": GOAL[1]}, headers=headers)
    assert r.status_code == 200, r.text


@contextmanager
def uvicorn_in_thread(app: FastAPI, **config: Any) -> Iterator[str]:
    """A real uvicorn serving ``app`` on 127.0.0.1 from a thread; yields ``"host:port"``.

    The listening socket's send buffer is small and fixed (inherited by every connection, so
    the kernel does not autotune it), which lets a test fill a stalled client's buffer fast."""
    cfg = uvicorn.Config(app, log_level="warning", ws_per_message_deflate=False, **config)
    listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    listener.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 32768)
    listener.bind(("127.0.0.1", 0))
    srv = uvicorn.Server(cfg)
    thread = threading.Thread(target=srv.run, kwargs={"sockets": [listener]}, daemon=True)
    thread.start()
    deadline = time.monotonic() + 30
    while not srv.started and time.monotonic() < deadline:
        assert thread.is_alive(), "uvicorn stopped while starting"
        time.sleep(0.02)
    assert srv.started, "uvicorn did not start within 30 s"
    try:
        yield f"127.0.0.1:{listener.getsockname()[1]}"
    finally:
        srv.should_exit = True
        thread.join(15)
        listener.close()
