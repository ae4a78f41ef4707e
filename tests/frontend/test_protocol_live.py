"""The dashboard's own WebSocket traffic, as the browser receives it during a run, validates
against the schema the server publishes (GET /api/protocol.schema.json, docs/protocol.md)."""

from __future__ import annotations

import json

import jsonschema
from playwright.sync_api import Page, WebSocket

from tests.frontend.conftest import TOKEN, Console, Server
from tests.frontend.dash import Dash, wait_for

REST = {"Authorization": f"Bearer {TOKEN}", "X-Client-Id": "rest-protocol"}


def test_the_browser_s_live_messages_match_the_published_schema(
    page: tuple[Page, Console], server: Server
) -> None:
    pg, _ = page
    schema = server.http.get("/api/protocol.schema.json").json()
    validator = jsonschema.Draft202012Validator(schema)
    texts: list[str] = []

    def keep(payload: str | bytes) -> None:
        if isinstance(payload, str):  # binary messages are the JPEG frames
            texts.append(payload)

    def watch(ws: WebSocket) -> None:
        ws.on("framereceived", keep)

    pg.on("websocket", watch)
    Dash(pg, server).open()
    assert server.http.post("/api/lease", json={"takeover": True}, headers=REST).is_success
    wait_for(lambda: {_op(t) for t in texts} >= {"serverInfo", "state", "telemetry"}, 20, "ops", pg)
    assert server.http.post("/api/estop", headers=REST).is_success  # an event and a state
    wait_for(lambda: "event" in {_op(t) for t in texts}, 20, "an event", pg)
    assert server.http.post("/api/estop/clear", headers=REST).is_success
    wait_for(lambda: len(texts) > 10, 20, "more than ten messages to check", pg)
    errors = [
        f"{_op(t)}: {e.message}" for t in list(texts) for e in validator.iter_errors(json.loads(t))
    ]
    assert errors == [], errors[:5]


def _op(text: str) -> str:
    return str(json.loads(text).get("op"))
