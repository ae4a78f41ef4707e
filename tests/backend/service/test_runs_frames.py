"""The frame archive over REST: a sim run's stream JPEGs, the manifest, nearest-at-or-before
lookup and 404 reasons outside the archive; the mp4v segments stay downloadable."""

from __future__ import annotations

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


def test_no_archive_when_recording_frames_is_off(tmp_path: Path) -> None:
    with client_for(tmp_path, record_frames=False, record_video=False) as c:
        arm(c)
        run_id = c.post("/api/runs", json={}, headers=OP).json()["run_id"]
        poll(lambda: c.get(f"/api/runs/{run_id}").json()["status"] != "running")
        r = c.get(f"/api/runs/{run_id}/frames")
        assert r.status_code == 404 and r.json()["detail"] == f"run {run_id} has no frame archive"
