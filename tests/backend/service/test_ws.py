"""``/ws`` through TestClient: serverInfo, binary frames, telemetry, ping, size limit."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
from fastapi.testclient import TestClient

from backend.service import create_app
from backend.service.broadcast import FRAME_HEADER, OP_FRAME
from backend.settings import Settings
from tests.backend.fakes import make_rig, small_world
from tests.backend.service.support import OP, arm, client_for


def test_server_info_frames_and_telemetry(tmp_path: Path) -> None:
    settings = Settings(data_dir=tmp_path, frontend_dir=tmp_path / "none")
    rig = make_rig(settings, small_world(size=(2048, 300)))
    with TestClient(create_app(settings, rig)) as c, c.websocket_connect("/ws") as ws:
        info = ws.receive_json()
        assert info["op"] == "serverInfo" and info["version"] == 1
        assert info["frame"] == {"width": 2048, "height": 300}
        assert info["stream"] == {"width": 1024, "height": 150}
        assert info["um_per_px"] == pytest.approx(5.0 / 8.0)
        assert ws.receive_json()["op"] == "state"
        frames: list[bytes] = []
        telemetry: list[dict[str, Any]] = []
        while len(frames) < 3 or len(telemetry) < 3:
            msg = ws.receive()
            if msg.get("bytes"):
                frames.append(msg["bytes"])
            elif (data := json.loads(msg["text"]))["op"] == "telemetry":
                telemetry.append(data)
        opcode, seq, t_capture, t_sent = FRAME_HEADER.unpack(frames[-1][: FRAME_HEADER.size])
        assert opcode == OP_FRAME and t_sent >= t_capture
        jpeg = np.frombuffer(frames[-1][FRAME_HEADER.size :], np.uint8)
        decoded = cv2.imdecode(jpeg, cv2.IMREAD_COLOR)
        assert decoded is not None and decoded.shape == (150, 1024, 3)
        t = telemetry[-1]
        assert {"seq", "t_capture", "state", "fps", "stage_ms", "n_obstacles"} <= set(t)
        assert t["state"] == "idle" and "pipeline" in t["stage_ms"]


def test_events_and_state_reach_the_socket(tmp_path: Path) -> None:
    with client_for(tmp_path) as c, c.websocket_connect("/ws") as ws:
        arm(c)
        c.post("/api/runs", json={}, headers=OP)
        seen: set[str] = set()
        states: set[str] = set()
        while "run_complete" not in seen:
            msg = ws.receive()
            if msg.get("text"):
                data = json.loads(msg["text"])
                if data["op"] == "event":
                    seen.add(data["kind"])
                elif data["op"] == "state":
                    states.add(data["state"])
        assert {"control", "run_started", "target_reached"} <= seen
        assert {"running", "idle"} <= states


def test_ping_pong_and_oversized_message(tmp_path: Path) -> None:
    with client_for(tmp_path, ws_max_message_bytes=512) as c:
        with c.websocket_connect("/ws") as ws:
            ws.send_text(json.dumps({"op": "ping"}))
            while True:
                msg = ws.receive()
                if msg.get("text") and json.loads(msg["text"])["op"] == "pong":
                    break
        with c.websocket_connect("/ws") as ws:
            ws.send_text("x" * 2000)
            code = None
            for _ in range(10_000):
                msg = ws.receive()
                if msg["type"] == "websocket.close":
                    code = msg["code"]
                    break
            assert code == 1009
