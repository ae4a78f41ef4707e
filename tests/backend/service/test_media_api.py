"""Recording on demand through TestClient on the sim test rig (issue #17 item 5): a clip of the
stream that decodes, named by clip and start time; a snapshot's PNG and JSON; refusals."""

from __future__ import annotations

import json
import re
from pathlib import Path

import cv2
import numpy as np
import pytest
from fastapi.testclient import TestClient

from tests.backend.service.support import OP, client_for, poll, service

NAME = re.compile(r"^clip-0001_\d{4}-\d\d-\d\dT\d\d-\d\d-\d\dZ_segment-00\.mp4$")


def frames_streamed(c: TestClient, n: int) -> None:
    start = service(c).hub.encoder.encoded
    poll(lambda: service(c).hub.encoder.encoded >= start + n, 30)


def test_a_clip_records_the_stream_until_stopped_and_plays_back(tmp_path: Path) -> None:
    with client_for(tmp_path) as c:
        frames_streamed(c, 1)
        r = c.post("/api/clips", headers=OP)
        assert r.status_code == 200 and r.json()["recording"] == 1 and r.json()["files"] == []
        assert c.post("/api/clips", headers=OP).status_code == 409  # one at a time
        frames_streamed(c, 20)
        clips = service(c).hub.clips
        clips.closed.clear()
        assert c.post("/api/clips/stop", headers=OP).json()["recording"] is None
        assert clips.closed.wait(30)
        files = c.get("/api/clips").json()["files"]
        assert len(files) == 1 and NAME.match(files[0]["name"]), files
        body = c.get(files[0]["url"])
        assert body.status_code == 200 and body.headers["content-type"] == "video/mp4"
        saved = tmp_path / "clip.mp4"
        saved.write_bytes(body.content)
        cap = cv2.VideoCapture(str(saved))
        n = 0
        while cap.read()[0]:
            n += 1
        assert n >= 15  # the frames streamed while it recorded (the queue may drop a few)
        assert c.post("/api/clips/stop", headers=OP).status_code == 200  # nothing to stop
        for bad in ("../parkour.sqlite3", "clip-0001.mp4", files[0]["name"] + "x"):
            assert c.get(f"/api/clips/{bad}").status_code == 404


def test_a_snapshot_keeps_the_frame_and_its_telemetry(tmp_path: Path) -> None:
    with client_for(tmp_path) as c:
        frames_streamed(c, 1)
        r = c.post("/api/snapshots", headers=OP)
        assert r.status_code == 200, r.text
        snap = r.json()
        png = c.get(snap["png_url"])
        image = cv2.imdecode(np.frombuffer(png.content, np.uint8), cv2.IMREAD_COLOR)
        assert image is not None and image.shape == (300, 400, 3)  # the rig's frame, full size
        row = c.get(snap["json_url"]).json()
        assert row["op"] == "telemetry" and f"seq-{row['seq']:06d}" in snap["stem"]
        assert json.loads(c.get(snap["json_url"]).text)["seq"] == row["seq"]
        assert c.get("/api/snapshots/..%2Fparkour.sqlite3").status_code == 404


def test_a_full_disk_keeps_no_half_snapshot(tmp_path: Path) -> None:
    with client_for(tmp_path) as c:
        frames_streamed(c, 1)
        settings = service(c).settings
        settings.snapshots_dir.parent.mkdir(parents=True, exist_ok=True)
        settings.snapshots_dir.write_text("not a directory")  # mkdir fails as on a bad disk
        r = c.post("/api/snapshots", headers=OP)
        assert r.status_code == 507 and "not written" in r.json()["detail"]


def test_clips_keep_the_disk_floor_as_runs_do(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    with client_for(tmp_path) as c:
        frames_streamed(c, 1)
        store = service(c).store
        assert c.post("/api/clips", headers=OP).json()["recording"] == 1
        monkeypatch.setattr(store, "refuse_recording", lambda: "0.4 GB free, below the 1 GB floor")
        stopped = poll(
            lambda: c.get("/api/clips").json()["recording"] is None and c.get("/api/clips").json()
        )
        assert "clip stopped: 0.4 GB free" in stopped["fault"]
        r = c.post("/api/clips", headers=OP)
        assert r.status_code == 409 and "cannot record a clip: 0.4 GB free" in r.json()["detail"]
