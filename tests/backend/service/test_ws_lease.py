"""Lease changes reach every ``/ws`` client at once as ``op: lease`` (taken, released,
taken over), and a new client gets the current holder on connect."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from starlette.testclient import WebSocketTestSession

from tests.backend.service.support import client_for


def next_lease(ws: WebSocketTestSession) -> dict[str, Any]:
    for _ in range(100_000):
        msg = ws.receive()
        if msg.get("text") and (data := json.loads(msg["text"]))["op"] == "lease":
            return dict(data)
    raise AssertionError("no lease message")


def test_lease_changes_are_pushed_to_every_client(tmp_path: Path) -> None:
    a, b = {"X-Client-Id": "alice"}, {"X-Client-Id": "bob"}
    with client_for(tmp_path) as c, c.websocket_connect("/ws") as w1:
        assert next_lease(w1)["holder"] is None  # on connect
        with c.websocket_connect("/ws") as w2:
            assert next_lease(w2)["holder"] is None
            assert c.post("/api/lease", json={}, headers=a).status_code == 200
            for ws in (w1, w2):
                msg = next_lease(ws)
                assert msg["holder"] == "alice@testclient" and msg["since"] > 0
            assert c.post("/api/lease", json={}, headers=a).status_code == 200  # no change
            assert c.post("/api/lease", json={"takeover": True}, headers=b).status_code == 200
            assert [next_lease(ws)["holder"] for ws in (w1, w2)] == ["bob@testclient"] * 2
            assert c.delete("/api/lease", headers=b).status_code == 200
            assert [next_lease(ws)["holder"] for ws in (w1, w2)] == [None, None]
        with c.websocket_connect("/ws") as w3:
            c.post("/api/lease", json={}, headers=a)
            assert next_lease(w3)["holder"] is None  # the state on connect comes first
            assert next_lease(w3)["holder"] == "alice@testclient"
