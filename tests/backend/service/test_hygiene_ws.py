"""``/ws`` hygiene through TestClient: a message flood is closed with 1008, the connection cap
answers 503 at the handshake, and a foreign ``Origin`` or ``Host`` never gets the stream."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from starlette.testclient import TestClient, WebSocketDenialResponse

from backend.service import create_app
from backend.settings import Settings
from tests.backend.fakes import make_rig
from tests.backend.service.support import client_for, service


def close_code(ws: object, limit: int = 20_000) -> int | None:
    for _ in range(limit):
        msg = ws.receive()  # type: ignore[attr-defined]
        if msg["type"] == "websocket.close":
            return int(msg["code"])
    return None


def test_a_ping_flood_is_closed_with_a_policy_code(tmp_path: Path) -> None:
    with client_for(tmp_path, ws_messages_per_s=5, ws_message_burst=20) as c:
        with c.websocket_connect("/ws") as ws:
            for _ in range(200):
                ws.send_text(json.dumps({"op": "ping"}))
            assert close_code(ws) == 1008
        with c.websocket_connect("/ws") as ws:  # a polite client is still served
            ws.send_text(json.dumps({"op": "ping"}))
            for _ in range(20_000):
                msg = ws.receive()
                if msg.get("text") and json.loads(msg["text"])["op"] == "pong":
                    break
            else:
                raise AssertionError("no pong")


def test_hostile_messages_do_not_kill_the_connection_handler(tmp_path: Path) -> None:
    with client_for(tmp_path) as c, c.websocket_connect("/ws") as ws:
        ws.send_text("[" * 2000 + '"ping"' + "]" * 2000)  # deep nesting, under 4 KiB
        ws.send_text('"ping"')
        ws.send_bytes(b"\xff" * 100)
        ws.send_text(json.dumps({"op": "ping"}))
        for _ in range(20_000):
            msg = ws.receive()
            assert msg["type"] != "websocket.close"
            if msg.get("text") and json.loads(msg["text"])["op"] == "pong":
                break
        else:
            raise AssertionError("no pong")


def test_the_connection_cap_refuses_with_503_and_frees_slots(tmp_path: Path) -> None:
    with client_for(tmp_path, ws_max_clients=2) as c:
        with c.websocket_connect("/ws") as w1, c.websocket_connect("/ws") as w2:
            assert w1.receive_json()["op"] == w2.receive_json()["op"] == "serverInfo"
            with pytest.raises(WebSocketDenialResponse) as refused, c.websocket_connect("/ws"):
                pass
            assert refused.value.status_code == 503
            assert "try again later" in refused.value.json()["detail"]
        with c.websocket_connect("/ws") as w3:  # both left: a slot is free again
            assert w3.receive_json()["op"] == "serverInfo"
        assert service(c).broadcaster.connections == 0


@pytest.mark.parametrize("origin", ["http://evil.example", "null", "http://127.0.0.1.evil:80"])
def test_a_foreign_origin_gets_no_stream(tmp_path: Path, origin: str) -> None:
    with client_for(tmp_path) as c:
        with (
            pytest.raises(WebSocketDenialResponse) as refused,
            c.websocket_connect("/ws", headers={"Origin": origin}),
        ):
            pass
        assert refused.value.status_code == 403
        with c.websocket_connect("/ws", headers={"Origin": "http://testserver"}) as ws:
            assert ws.receive_json()["op"] == "serverInfo"


def test_a_configured_origin_is_allowed_on_the_socket(tmp_path: Path) -> None:
    lab = {"Origin": "http://dash.lab:3000"}
    with (
        client_for(tmp_path, cors_origins=[lab["Origin"]]) as c,
        c.websocket_connect("/ws", headers=lab) as ws,
    ):
        assert ws.receive_json()["op"] == "serverInfo"


def test_dns_rebinding_host_gets_neither_stream_nor_control(tmp_path: Path) -> None:
    settings = Settings(data_dir=tmp_path, frontend_dir=tmp_path / "none")
    app = create_app(settings, make_rig(settings))
    with TestClient(app, base_url="http://evil.example:8102") as c:
        with (
            pytest.raises(WebSocketDenialResponse) as refused,
            c.websocket_connect("/ws", headers={"host": "evil.example:8102"}),
        ):
            pass
        assert refused.value.status_code == 400
        r = c.post("/api/lease", json={"takeover": True}, headers={"X-Client-Id": "x"})
        assert r.status_code == 400 and "evil.example" in r.json()["detail"]
        assert c.post("/api/estop/clear").status_code == 400
        assert c.get("/api/state").status_code == 400
        assert app.state.service.lease.state.holder is None
    for host in ("localhost:8000", "127.0.0.1:8000", "[::1]:8000"):
        with TestClient(create_app(settings, make_rig(settings)), base_url=f"http://{host}") as c:
            assert c.post("/api/lease", json={}).status_code == 200, host


def test_by_default_only_loopback_names_are_served(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv("PARKOUR_ALLOWED_HOSTS")  # the suite serves TestClient's name too
    settings = Settings(data_dir=tmp_path, frontend_dir=tmp_path / "none")
    with TestClient(create_app(settings, make_rig(settings))) as c:  # Host: testserver
        r = c.get("/api/state")
        assert r.status_code == 400 and "testserver" in r.json()["detail"]
