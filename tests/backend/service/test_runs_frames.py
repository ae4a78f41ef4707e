"""The frame archive over REST: a sim run's stream JPEGs, the manifest, nearest-at-or-before
lookup and 404 reasons outside the archive; the mp4v segments stay downloadable."""

from __future__ import annotations

import sqlite3
from pathlib import Path

import cv2
import numpy as np

from tests.backend.service.support import OP, arm, client_for, poll


def test_a_run_is_replayable_frame_by_frame(tmp_path: Path) -> None:
    with client_for(tmp_path, stream_max_width=256) as c:
        arm(c)
        run_id = c.post("/api/runs", json={}, headers=OP).json()["run_id"]
        poll(lambda: c.get(f"/api/runs/{run_id}").json()["status"] != "running")
        m = poll(lambda: (x := c.get(f"/api/runs/{run_id}/frames").json())["count"] > 3 and x)
        assert m["first_seq"] <= m["last_seq"] and m["width"] == 256 and m["fps"] > 0
        assert m["url"] == f"/api/runs/{run_id}/frames/{{seq}}.jpg"
        rows = c.get(f"/api/runs/{run_id}/telemetry.csv").text.splitlines()[1:]
        telemetry_seqs = [int(r.split(",")[0]) for r in rows]
        assert m["first_seq"] >= telemetry_seqs[0] and m["last_seq"] <= telemetry_seqs[-1]

        r = c.get(f"/api/runs/{run_id}/frames/{m['last_seq']}.jpg")
        assert r.status_code == 200 and r.headers["content-type"] == "image/jpeg"
        assert int(r.headers["x-frame-seq"]) == m["last_seq"]
        img = cv2.imdecode(np.frombuffer(r.content, np.uint8), cv2.IMREAD_COLOR)
        assert img is not None and img.shape[1] == 256
        first = c.get(f"/api/runs/{run_id}/frames/{m['first_seq']}.jpg")
        assert int(first.headers["x-frame-seq"]) == m["first_seq"]
        assert float(first.headers["x-frame-t-capture"]) == m["t_first"]
        mid = c.get(f"/api/runs/{run_id}/frames/{(m['first_seq'] + m['last_seq']) // 2}.jpg")
        assert m["first_seq"] <= int(mid.headers["x-frame-seq"]) <= m["last_seq"]

        for seq in (m["first_seq"] - 1, m["last_seq"] + 1):
            r = c.get(f"/api/runs/{run_id}/frames/{seq}.jpg")
            assert r.status_code == 404 and "outside the archived frames" in r.json()["detail"]
        r = c.get(f"/api/runs/{run_id}/frames/abc.jpg")
        assert r.status_code == 422
        assert c.get(f"/api/runs/{run_id + 1}/frames").status_code == 404
        video = poll(lambda: c.get(f"/api/runs/{run_id}/video").json()["segments"])
        assert c.get(video[0]["url"]).headers["content-type"] == "video/mp4"
        assert video[0]["status"] == "finalised"  # closed on stop: playable


def test_no_archive_when_recording_frames_is_off(tmp_path: Path) -> None:
    with client_for(tmp_path, record_frames=False, record_video=False) as c:
        arm(c)
        run_id = c.post("/api/runs", json={}, headers=OP).json()["run_id"]
        poll(lambda: c.get(f"/api/runs/{run_id}").json()["status"] != "running")
        r = c.get(f"/api/runs/{run_id}/frames")
        assert r.status_code == 404 and r.json()["detail"] == f"run {run_id} has no frame archive"


def test_a_run_whose_recording_folders_cannot_be_made_starts_degraded_not_500(
    tmp_path: Path,
) -> None:
    for name in ("frames", "video"):  # a file where each folder should be
        (tmp_path / name).write_text("not a folder")
    with client_for(tmp_path) as c:
        arm(c)
        r = c.post("/api/runs", json={}, headers=OP)
        assert r.status_code == 201, r.text  # before: 500, with the coils already driven
        run_id = r.json()["run_id"]
        state = poll(lambda: (s := c.get("/api/state").json()) and not s["recording_ok"] and s)
        assert state["state"] == "running" or state["run_id"] is None
        assert "frames" in state["recording_error"] or "video" in state["recording_error"]
        run = poll(
            lambda: (x := c.get(f"/api/runs/{run_id}").json())["recording"] == "degraded" and x
        )
        assert run["status"] in ("running", "success")
        events = c.get(f"/api/runs/{run_id}/events").json()
        assert [e["kind"] for e in events].count("run_started") == 1
        assert any((e["data"] or {}).get("recording") == "degraded" for e in events)
        poll(lambda: c.get(f"/api/runs/{run_id}").json()["status"] != "running")
        assert c.get(f"/api/runs/{run_id}/telemetry.csv").text.count("\n") > 3  # still kept


def test_a_segment_left_open_by_a_kill_is_not_listed_as_playable(tmp_path: Path) -> None:
    with client_for(tmp_path, record_frames=False) as c:
        arm(c)
        run_id = c.post("/api/runs", json={}, headers=OP).json()["run_id"]
        poll(lambda: c.get(f"/api/runs/{run_id}").json()["status"] != "running")
        poll(lambda: c.get(f"/api/runs/{run_id}/video").json()["segments"])
    db = sqlite3.connect(tmp_path / "parkour.sqlite3")
    with db:  # what a kill -9 leaves: the run running and its segment still recording
        db.execute("UPDATE runs SET status='running' WHERE id=?", (run_id,))
        db.execute("UPDATE video_segments SET status='recording' WHERE run_id=?", (run_id,))
    db.close()
    with client_for(tmp_path, record_frames=False) as c:
        video = c.get(f"/api/runs/{run_id}/video").json()
        assert video["segments"] == []
        assert [s["status"] for s in video["unfinished"]] == ["unreadable"]
        assert c.get(f"/api/runs/{run_id}/video/0.mp4").status_code == 404
        assert c.get(f"/api/runs/{run_id}").json()["status"] == "fail"
