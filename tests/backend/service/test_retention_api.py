"""DELETE /api/runs/{id}, the pin flag and PARKOUR_RETENTION on a real run's files."""

from __future__ import annotations

import time
from pathlib import Path

from fastapi.testclient import TestClient

from backend.service.retention import run_paths
from tests.backend.fakes import START
from tests.backend.service.support import OP, arm, client_for, poll, service


def _start_run(c: TestClient) -> int:
    arm(c)
    return int(c.post("/api/runs", json={}, headers=OP).json()["run_id"])


def _finished_run(c: TestClient) -> int:
    run_id = _start_run(c)
    poll(lambda: c.get(f"/api/runs/{run_id}").json()["status"] != "running")
    poll(lambda: c.get(f"/api/runs/{run_id}/video").json()["segments"])
    return run_id


def _files(c: TestClient, run_id: int) -> list[Path]:
    svc = service(c)
    return [p for p in run_paths(svc.settings, svc.store, run_id) if p.exists()]


def test_delete_removes_the_record_telemetry_and_files(tmp_path: Path) -> None:
    with client_for(tmp_path) as c:
        run_id = _finished_run(c)
        files = _files(c, run_id)
        assert files and service(c).store.count_telemetry(run_id) > 0
        r = c.delete(f"/api/runs/{run_id}", headers=OP)
        assert r.status_code == 200 and r.json()["freed_bytes"] > 0
        assert c.get(f"/api/runs/{run_id}").status_code == 404
        assert service(c).store.count_telemetry(run_id) == 0
        assert not any(p.exists() for p in files)
        deleted = [e for e in service(c).store.events() if e.kind == "run_deleted"]
        assert deleted and deleted[0].client == "op1@testclient"
        assert c.delete(f"/api/runs/{run_id}", headers=OP).status_code == 404


def test_the_active_run_cannot_be_deleted_and_viewers_cannot_delete(tmp_path: Path) -> None:
    with client_for(tmp_path) as c:
        arm(c)
        c.put("/api/targets", json={"points": [[390, 290]]}, headers=OP)
        run_id = c.post("/api/runs", json={}, headers=OP).json()["run_id"]
        r = c.delete(f"/api/runs/{run_id}", headers=OP)
        assert r.status_code == 409 and "stop it first" in r.text
        assert c.delete(f"/api/runs/{run_id}", headers={"X-Client-Id": "v"}).status_code == 403
        assert c.get(f"/api/runs/{run_id}").json()["status"] == "running"


def test_retention_deletes_the_oldest_unpinned_run_and_keeps_the_pinned(tmp_path: Path) -> None:
    with client_for(tmp_path, retention="max_gb=0.000001") as c:  # 1 kB: every run is over
        first = _start_run(c)  # pinned while it runs, so no pass can take it
        assert c.put(f"/api/runs/{first}/pin", json={"pinned": True}, headers=OP).is_success
        assert c.get(f"/api/runs/{first}").json()["pinned"] == 1
        poll(lambda: c.get(f"/api/runs/{first}").json()["status"] != "running")
        # back to the start: the robot is still selected and tracked where the first run left it
        c.put("/api/targets", json={"points": [list(START)]}, headers=OP)
        second = int(c.post("/api/runs", json={}, headers=OP).json()["run_id"])
        pruner = service(c).pruner
        deadline = time.monotonic() + 30
        while c.get(f"/api/runs/{second}").status_code != 404:
            pruner.prune()  # the pass after the run's end may still be running: run one more
            assert time.monotonic() < deadline, "retention never deleted the unpinned run"
        assert c.get(f"/api/runs/{first}").status_code == 200  # pinned: kept over the cap
        # the pass logs its event after its deletions: the 404 above can come first
        poll(lambda: "retention" in [e.kind for e in service(c).store.events()], timeout=30)


def test_a_bad_retention_setting_is_refused_with_its_keys(tmp_path: Path) -> None:
    from pydantic import ValidationError

    from backend.settings import Settings

    try:
        Settings(data_dir=tmp_path, retention="max_size=3")
    except ValidationError as exc:
        assert "max_gb" in str(exc)
    else:
        raise AssertionError("a bad PARKOUR_RETENTION was accepted")
