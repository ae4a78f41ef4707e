"""Exports stream in bounded memory from a read-only connection, with no effect on the loop
(issue: two CSV downloads of a 300 k-row run froze the loop ≈ 10 s and grew RSS by 1.8 GB)."""

from __future__ import annotations

import csv
import io
import json
import sqlite3
import statistics
import threading
from pathlib import Path

import pytest
from pydantic import SecretStr

from tests.backend.service.support import OP, arm, auth, client_for, poll, service

ROWS = 300_000  # ≈ 3.3 h at 25 fps
ROW = {
    "robot_state": "tracking", "robot": {"x": 101.5, "y": 202.25, "vx": 0.5, "vy": -0.25},
    "speed_px_frame": 0.56, "speed_um_s": 120.4, "mode": "global", "case": None,
    "target": [300.0, 220.0], "target_index": 0, "distance": 123.45,
    "steer_point": [150.0, 120.0], "plan_status": "exact", "vetoed": False,
    "command": {"alpha": 1.23456, "beta": 1.5708, "frequency": 35.0, "amplitude": 1.0},
    "n_obstacles": 12, "run_id": 1, "state": "running", "stale": False, "lost_frames": 0,
    "fps": 25.0, "stage_ms": {"segment": 3.2, "track": 0.4, "plan": 1.1, "pipeline": 5.0},
}  # fmt: skip


def rss_kb() -> int:
    """Resident set size [kB] (``VmRSS`` in /proc/self/status)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    raise AssertionError("no VmRSS")


class PeakRss(threading.Thread):
    """Samples ``VmRSS`` every 5 ms until stopped; ``peak`` [kB]."""

    def __init__(self) -> None:
        super().__init__(daemon=True)
        self.peak = rss_kb()
        self.stop = threading.Event()

    def run(self) -> None:
        while not self.stop.wait(0.005):
            self.peak = max(self.peak, rss_kb())


def insert_run(db_path: Path, run_id: int, rows: int) -> None:
    """A finished run of ``rows`` telemetry rows, written straight into the database."""
    data = json.dumps(ROW)
    db = sqlite3.connect(db_path, isolation_level=None)
    db.execute("BEGIN")
    db.execute(
        "INSERT INTO runs (id, started_at, ended_at, status, reason, params, rig, "
        "software_version, targets, waypoints) VALUES (?, 1.7e9, 1.7e9, 'success', 'x', "
        "'{}', '{}', 'test', '[]', '[]')",
        (run_id,),
    )
    db.executemany(
        "INSERT INTO telemetry (run_id, seq, t_capture, data) VALUES (?, ?, ?, ?)",
        ((run_id, seq, 1.7e9 + seq / 25, data) for seq in range(rows)),
    )
    db.execute("COMMIT")
    db.close()


@pytest.mark.slow
@pytest.mark.timeout(900)  # the export child runs at nice 10: on a loaded 2-core box, ~1.5 min
def test_a_300k_row_csv_streams_in_bounded_memory_while_the_loop_runs(tmp_path: Path) -> None:
    with client_for(tmp_path, record_video=False, record_frames=False) as c:
        svc = service(c)
        insert_run(svc.store.path, 900, ROWS)
        n_quiet = len(svc.runner.cycle_ms)
        poll_until = svc.runner.status.seq + 50
        while svc.runner.status.seq < poll_until:  # a quiet reference: 50 loop cycles
            threading.Event().wait(0.02)
        quiet = list(svc.runner.cycle_ms)[n_quiet:]
        sampler = PeakRss()
        base = rss_kb()
        sampler.start()
        seqs: list[int] = []
        n_before, lines, header = len(svc.runner.cycle_ms), 0, ""
        with c.stream("GET", "/api/runs/900/telemetry.csv") as r:
            assert r.status_code == 200 and r.headers["content-type"].startswith("text/csv")
            for i, text in enumerate(r.iter_text()):
                if i == 0:
                    header = text
                lines += text.count("\n")
                if i % 20 == 0:
                    seqs.append(svc.runner.status.seq)
        sampler.stop.set()
        sampler.join()
        during = list(svc.runner.cycle_ms)[n_before:]
    growth_mb = (sampler.peak - base) / 1024

    def p99(xs: list[float]) -> float:
        return statistics.quantiles(xs, n=100)[98]

    print(
        f"\n{ROWS} rows: RSS {base / 1024:.0f} MB → peak {sampler.peak / 1024:.0f} MB "
        f"(+{growth_mb:.1f} MB); loop p99 {p99(quiet):.2f} ms quiet, {p99(during):.2f} ms "
        f"during the export ({len(during)} cycles)"
    )
    assert lines == ROWS + 1
    columns = next(csv.reader(io.StringIO(header)))
    times = ["seq", "t [s]", "t_capture [epoch s]", "time_utc [ISO 8601]"]
    assert columns[:5] == [*times, "robot_state"]
    assert "command.alpha [rad]" in columns
    assert growth_mb < 50
    assert len(seqs) > 3 and all(b > a for a, b in zip(seqs, seqs[1:], strict=False))  # frames


def test_a_live_runs_csv_is_a_snapshot_of_the_rows_so_far(tmp_path: Path) -> None:
    with client_for(tmp_path, record_video=False, record_frames=False) as c:
        svc = service(c)
        insert_run(svc.store.path, 901, 4500)
        r = c.get("/api/runs/901/telemetry.csv")
        rows = list(csv.DictReader(io.StringIO(r.text)))
        assert [int(x["seq"]) for x in rows] == list(range(4500))  # across chunks, in order
        assert rows[0]["robot.x [px]"] == "101.5" and rows[-1]["command.frequency [Hz]"] == "35.0"
        assert c.get("/api/runs/999/telemetry.csv").status_code == 404
        # one filed row for the replay; rows filed with no overlay column come back with none
        row = c.get("/api/runs/901/telemetry/10").json()
        assert (row["seq"], row["robot"]["x"], row["obstacles"]) == (10, 101.5, [])
        assert c.get("/api/runs/901/telemetry/99999").json()["seq"] == 4499  # at or before
        assert c.get("/api/runs/999/telemetry/1").status_code == 404


def test_downloads_are_named_by_run_and_start_time(tmp_path: Path) -> None:
    with client_for(tmp_path, record_frames=False) as c:
        svc = service(c)
        insert_run(svc.store.path, 12, 30)  # started 1.7e9 s: 2023-11-14T22:13:20Z
        r = c.get("/api/runs/12/telemetry.csv")
        disposition = 'attachment; filename="run-000012_2023-11-14T22-13Z_telemetry.csv"'
        assert r.headers["content-disposition"] == disposition
        arm(c)
        run_id = c.post("/api/runs", json={}, headers=OP).json()["run_id"]
        poll(lambda: c.get(f"/api/runs/{run_id}").json()["status"] != "running")
        segments = poll(lambda: c.get(f"/api/runs/{run_id}/video").json()["segments"])
        name = f"run-{run_id:06d}.mp4" if len(segments) == 1 else f"run-{run_id:06d}_part-01.mp4"
        assert segments[0]["filename"] == name
        video = c.get(segments[0]["url"])
        assert video.headers["content-disposition"] == f'attachment; filename="{name}"'
        assert "0.mp4" not in video.headers["content-disposition"].replace(name, "")


def test_a_runs_note_and_tags_are_edited_with_the_token_and_checked(tmp_path: Path) -> None:
    token = "t0ken-for-notes"
    with client_for(tmp_path, token=SecretStr(token)) as c:
        insert_run(service(c).store.path, 5, 3)
        body = {"note": "  tracking lost near the bifurcation ", "tags": ["phantom", "rl", "rl"]}
        assert c.patch("/api/runs/5", json=body, headers=OP).status_code == 401  # no token
        r = c.patch("/api/runs/5", json=body, headers=auth(token))  # no lease needed
        assert r.status_code == 200, r.text
        assert r.json() == {
            "run_id": 5, "note": "tracking lost near the bifurcation", "tags": ["phantom", "rl"],
        }  # fmt: skip
        run = c.get("/api/runs/5").json()
        note = "tracking lost near the bifurcation"
        assert (run["note"], run["tags"]) == (note, ["phantom", "rl"])
        assert c.patch("/api/runs/5", json={"tags": []}, headers=auth(token)).is_success
        run = c.get("/api/runs/5").json()  # the note is kept when only the tags are sent
        assert (run["note"], run["tags"]) == (note, [])
        cleared = c.patch("/api/runs/5", json={"note": " "}, headers=auth(token))
        assert cleared.json()["note"] is None
        many = [f"t{i}" for i in range(21)]
        for bad in ({"tags": ["two words"]}, {"tags": ["x" * 33]}, {"tags": many},
                    {"note": "x" * 501}, {"colour": "red"}):  # fmt: skip
            r = c.patch("/api/runs/5", json=bad, headers=auth(token))
            assert r.status_code == 422, (bad, r.text)
        assert c.patch("/api/runs/77", json={"note": "x"}, headers=auth(token)).status_code == 404
        edits = [e.data or {} for e in service(c).store.events() if e.kind == "control"]
        assert [d["run"] for d in edits if d.get("action") == "annotate_run"] == [5] * 3
        assert c.get("/api/runs").json()[0]["tags"] == []
