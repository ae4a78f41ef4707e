"""The /ws protocol: every message the server sends validates against the published models
(unknown fields are refused), and docs/protocol.schema.json is the schema the code publishes."""

from __future__ import annotations

import json
from pathlib import Path

from starlette.testclient import WebSocketTestSession

from backend.service.protocol import MESSAGE, protocol_schema
from tests.backend.service.support import OP, arm, client_for, poll

SCHEMA_FILE = Path(__file__).resolve().parents[3] / "docs" / "protocol.schema.json"


def _ops(ws: WebSocketTestSession, wanted: set[str], limit: int = 2000) -> dict[str, int]:
    seen: dict[str, int] = {}
    for _ in range(limit):
        msg = ws.receive()
        if msg.get("text"):
            data = json.loads(msg["text"])
            MESSAGE.validate_python(data)  # raises on a field the protocol does not name
            seen[data["op"]] = seen.get(data["op"], 0) + 1
        if wanted <= set(seen):
            return seen
    raise AssertionError(f"saw only {seen} of {wanted}")


def test_every_live_message_validates_against_the_protocol(tmp_path: Path) -> None:
    with client_for(tmp_path) as c, c.websocket_connect("/ws") as ws:
        assert set(_ops(ws, {"serverInfo", "state", "lease"})) >= {"serverInfo", "state"}
        arm(c)
        run_id = c.post("/api/runs", json={}, headers=OP).json()["run_id"]
        ws.send_text(json.dumps({"op": "ping"}))
        seen = _ops(ws, {"telemetry", "event", "pong"})
        assert seen["telemetry"] >= 1
        poll(lambda: c.get(f"/api/runs/{run_id}").json()["status"] != "running")


def test_the_published_schema_is_the_code_s_and_the_docs_copy_is_current(
    tmp_path: Path,
) -> None:
    with client_for(tmp_path) as c:
        served = c.get("/api/protocol.schema.json").json()
    assert served == protocol_schema()
    assert json.loads(SCHEMA_FILE.read_text()) == served, (
        "docs/protocol.schema.json is stale: regenerate it (see docs/protocol.md)"
    )
    ops = {
        v["properties"]["op"]["const"]
        for v in served["$defs"].values()
        if "op" in v.get("properties", {})
    }
    assert ops == {
        "serverInfo", "state", "lease", "event", "telemetry", "speedCalibration", "protocol",
        "pong",
    }  # fmt: skip


def test_an_unknown_field_is_a_protocol_violation() -> None:
    lease = {"op": "lease", "t": 1.0, "holder": None, "since": None}
    MESSAGE.validate_python(lease)
    try:
        MESSAGE.validate_python({**lease, "surprise": 1})
    except ValueError as exc:
        assert "surprise" in str(exc)
    else:
        raise AssertionError("an unknown field passed")
