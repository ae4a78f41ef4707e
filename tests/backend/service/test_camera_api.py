"""``/api/camera`` through TestClient on the sim test rig (issue #17): the settings the sim
camera has, a change that dims the frames, refusals that change nothing, and the one-shot
auto-exposure that brings the brightness back."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from backend.service.camera_control import AUTO_TARGET_LEVEL, AUTO_TOLERANCE
from hardware.sim.render import NOMINAL_EXPOSURE_MS
from tests.backend.fakes import START
from tests.backend.service.support import OP, client_for, poll


def levels_after(c: TestClient, seq: int) -> dict[str, Any]:
    """The brightness of a frame at least two frames after ``seq`` (one may be in flight)."""

    def newer() -> Any:
        levels = c.get("/api/camera").json()["levels"]
        return levels is not None and levels["seq"] > seq + 2 and levels

    return dict(poll(newer, 15))


def test_the_sim_camera_says_what_it_has(tmp_path: Path) -> None:
    with client_for(tmp_path) as c:
        cam = c.get("/api/camera").json()
        assert cam["camera"] == "FaultyCamera"  # the test rig's wrapper of SimCamera
        assert cam["limits"] == {
            "exposure_ms": {"minimum": 0.05, "maximum": 40.0, "unit": "ms"},
            "gain_db": {"minimum": 0.0, "maximum": 24.0, "unit": "dB"},
        }
        assert cam["settings"] == {
            "exposure_ms": NOMINAL_EXPOSURE_MS, "gain_db": 0.0, "fps": None, "auto_exposure": None
        }  # fmt: skip
        levels = levels_after(c, -3)
        assert 150 < levels["mean"] < 230 and levels["saturated"] < 0.01


def test_a_shorter_exposure_dims_the_frames_and_auto_brings_them_back(tmp_path: Path) -> None:
    with client_for(tmp_path) as c:
        before = levels_after(c, -3)
        assert c.post("/api/lease", json={}, headers=OP).status_code == 200
        r = c.put("/api/camera", json={"exposure_ms": 0.8}, headers=OP)
        assert r.status_code == 200, r.text
        assert r.json()["settings"]["exposure_ms"] == 0.8
        dim = levels_after(c, r.json()["levels"]["seq"])
        assert dim["mean"] / before["mean"] == pytest.approx(0.4, rel=0.05)
        events = c.get("/api/events").json()
        assert any(e["data"].get("action") == "camera" for e in events if e["data"])

        r = c.post("/api/camera/auto", headers=OP)
        assert r.status_code == 200, r.text
        auto = r.json()
        assert auto["converged"] and auto["stopped_by"] == "target", auto
        assert abs(auto["mean"] - AUTO_TARGET_LEVEL) <= AUTO_TOLERANCE * AUTO_TARGET_LEVEL
        back = levels_after(c, auto["camera"]["levels"]["seq"])
        assert abs(back["mean"] - AUTO_TARGET_LEVEL) <= 2 * AUTO_TOLERANCE * AUTO_TARGET_LEVEL
        assert auto["camera"]["settings"]["exposure_ms"] > 0.8


def test_refused_changes_say_why_and_change_nothing(tmp_path: Path) -> None:
    with client_for(tmp_path) as c:
        assert c.put("/api/camera", json={"gain_db": 6}, headers={"X-Client-Id": "viewer"}
                     ).status_code == 403  # fmt: skip
        assert c.post("/api/lease", json={}, headers=OP).status_code == 200
        r = c.put("/api/camera", json={"fps": 30, "exposure_ms": 1.0}, headers=OP)
        assert r.status_code == 422 and "does not support fps" in r.json()["detail"]
        r = c.put("/api/camera", json={"gain_db": 30}, headers=OP)
        assert r.status_code == 422 and "outside" in r.json()["detail"], r.text
        raw = ('{"exposure_ms": 1e309}', '{"exposure_ms": -1}', '{"shutter": 3}', "[1]")
        for bad in raw:  # infinite, out of range, unknown, not an object
            json = {**OP, "Content-Type": "application/json"}
            r = c.put("/api/camera", content=bad, headers=json)
            assert r.status_code == 422, (bad, r.text)
        settings = c.get("/api/camera").json()["settings"]
        assert (settings["exposure_ms"], settings["gain_db"]) == (NOMINAL_EXPOSURE_MS, 0.0)


def test_a_measured_scale_reaches_every_page_the_next_run_and_a_restart(tmp_path: Path) -> None:
    with client_for(tmp_path) as c:
        rig_scale = c.get("/api/camera/scale").json()["rig_um_per_px"]
        assert c.get("/api/state").json()["um_per_px"] == rig_scale
        assert c.post("/api/lease", json={}, headers=OP).status_code == 200
        with c.websocket_connect("/ws") as ws:
            assert ws.receive_json()["op"] == "serverInfo"
            r = c.put("/api/camera/scale", json={"um_per_px": 0.65}, headers=OP)
            assert r.json()["um_per_px"] == 0.65 and r.json()["rig_um_per_px"] == rig_scale
            msg: dict[str, object] = {}
            for _ in range(500):  # the pushed serverInfo, among states, telemetry and frames
                raw = ws.receive()
                msg = json.loads(raw["text"]) if raw.get("text") else {}
                if msg.get("op") == "serverInfo":
                    break
            assert msg.get("op") == "serverInfo" and msg["um_per_px"] == 0.65
        assert c.get("/api/state").json()["um_per_px"] == 0.65
        assert c.post("/api/robot", json={"x": START[0], "y": START[1]}, headers=OP).is_success
        run = c.post("/api/runs", json={"kind": "manual"}, headers=OP).json()["run_id"]
        assert c.get(f"/api/runs/{run}").json()["params"]["um_per_px"] == 0.65
        for bad in (0, -1, 1e9, "x"):
            r = c.put("/api/camera/scale", json={"um_per_px": bad}, headers=OP)
            assert r.status_code == 422, bad
    with client_for(tmp_path) as c:  # kept while the rig's own stays what it was
        assert c.get("/api/camera/scale").json()["um_per_px"] == 0.65
    state = json.loads((tmp_path / "operator_state.json").read_text())
    state["scale"]["rig_um_per_px"] = rig_scale * 2  # the rig's config has changed since
    (tmp_path / "operator_state.json").write_text(json.dumps(state))
    with client_for(tmp_path) as c:
        assert c.get("/api/camera/scale").json()["um_per_px"] == rig_scale


def test_an_objective_preset_sets_the_scale_and_is_named_in_the_next_run(tmp_path: Path) -> None:
    """The rig's objectives (``[[optics.objectives]]``) are scale presets: choosing one sets
    its µm/px through the same path as the measuring tool, and the run records its name."""
    with client_for(tmp_path) as c:
        scale = c.get("/api/camera/scale").json()
        assert scale["objective"] is None
        presets = {o["name"]: o for o in scale["objectives"]}
        assert presets["10x"] == {"name": "10x", "magnification": 10.0, "um_per_px": 0.345}
        assert c.post("/api/lease", json={}, headers=OP).status_code == 200
        r = c.put("/api/camera/scale", json={"objective": "10x"}, headers=OP)
        assert r.status_code == 200, r.text
        assert (r.json()["um_per_px"], r.json()["objective"]) == (0.345, "10x")
        state = c.get("/api/state").json()
        assert (state["um_per_px"], state["objective"]) == (0.345, "10x")
        assert c.post("/api/robot", json={"x": START[0], "y": START[1]}, headers=OP).is_success
        run = c.post("/api/runs", json={"kind": "manual"}, headers=OP).json()["run_id"]
        params = c.get(f"/api/runs/{run}").json()["params"]
        assert (params["um_per_px"], params["objective"]) == (0.345, "10x")
        assert c.post("/api/runs/current/stop", headers=OP).status_code == 200
        for bad, why in (
            ({"objective": "63x"}, "no objective '63x' on this rig (4x, 10x, 20x, 40x)"),
            ({"objective": "10x", "um_per_px": 0.3}, "not both or neither"),
            ({}, "not both or neither"),
        ):
            r = c.put("/api/camera/scale", json=bad, headers=OP)
            assert r.status_code == 422 and why in r.text, (bad, r.text)
        assert c.get("/api/camera/scale").json()["objective"] == "10x"  # refusals change nothing
    with client_for(tmp_path) as c:  # the preset survives a restart, by name
        scale = c.get("/api/camera/scale").json()
        assert (scale["um_per_px"], scale["objective"]) == (0.345, "10x")
        assert c.post("/api/lease", json={}, headers=OP).status_code == 200
        r = c.put("/api/camera/scale", json={"um_per_px": 0.5}, headers=OP)
        assert r.json()["objective"] is None  # a value by hand is no preset's
