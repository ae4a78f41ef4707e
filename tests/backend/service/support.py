"""An app on the small sim test world, driven through Starlette's TestClient."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from fastapi import FastAPI
from fastapi.testclient import TestClient

from backend.service import create_app
from backend.service.core import Service
from backend.settings import Settings
from benchmarks._served import uvicorn_in_thread as uvicorn_in_thread  # shared with the bench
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
