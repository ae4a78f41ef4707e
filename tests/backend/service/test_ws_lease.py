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


def test_the_displaced_operator_is_told_who_took_control_and_why(tmp_path: Path) -> None:
    a, b = {"X-Client-Id": "alice"}, {"X-Client-Id": "bob"}
    with client_for(tmp_path) as c, c.websocket_connect("/ws") as ws:
        assert next_lease(ws)["holder"] is None
        assert c.post("/api/lease", json={}, headers=a).status_code == 200
        assert next_lease(ws) | {"t": 0, "since": 0} == {
            "op": "lease", "t": 0, "holder": "alice@testclient", "since": 0,
            "previous": None, "reason": None,
        }  # fmt: skip
        takeover = {"takeover": True, "reason": "bench check"}
        lease = c.post("/api/lease", json=takeover, headers=b).json()
        assert (lease["holder"], lease["previous"], lease["reason"]) == (
            "bob@testclient", "alice@testclient", "bench check",
        )  # fmt: skip
        msg = next_lease(ws)
        assert (msg["holder"], msg["previous"], msg["reason"]) == (
            "bob@testclient", "alice@testclient", "bench check",
        )  # fmt: skip
        events = c.get("/api/events").json()
        [event] = [e for e in events if e["kind"] == "lease_takeover"]
        assert event["message"] == "bob@testclient took control from alice@testclient: bench check"
        assert event["data"] == {"previous": "alice@testclient", "reason": "bench check"}
        assert c.get("/api/state").json()["lease"]["reason"] == "bench check"
        assert c.delete("/api/lease", headers=b).status_code == 200
        assert next_lease(ws)["reason"] is None  # the reason goes with the holder


def test_a_takeover_reason_is_bounded_text(tmp_path: Path) -> None:
    with client_for(tmp_path) as c:
        too_long = {"takeover": True, "reason": "x" * 201}
        r = c.post("/api/lease", json=too_long, headers={"X-Client-Id": "bob"})
        assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body", "reason"]
        body = b'{"takeover": true, "reason": "\\ud800"}'  # a lone surrogate, JSON-escaped
        ctype = {"X-Client-Id": "bob", "content-type": "application/json"}
        r = c.post("/api/lease", content=body, headers=ctype)
        assert r.status_code == 422 and "surrogate" in r.text
        assert c.get("/api/lease").json()["holder"] is None
