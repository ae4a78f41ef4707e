"""``parkour serve`` as a real process: SIGKILL mid-run leaves ``fail: interrupted`` with the
telemetry intact; SIGTERM ends the run ``abort: shutdown``; bad binds are refused."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from backend.recording.store import Store
from backend.settings import REPO_ROOT

OP = {"X-Client-Id": "crash-test"}
PARKOUR = [sys.executable, "-m", "backend.cli.main"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Server:
    def __init__(self, data: Path) -> None:
        self.port = _free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        env = os.environ | {
            "PYTHONPATH": str(REPO_ROOT),
            "PARKOUR_PIPELINE": "tests.backend.fakes:build_pipeline",
            "PARKOUR_SIM_SCENE": "dense",
            "PARKOUR_RECORD_VIDEO": "false",
            "PARKOUR_TELEMETRY_BATCH_ROWS": "10",
        }
        cmd = [*PARKOUR, "serve", "--port", str(self.port), "--data-dir", str(data)]
        self.log = data / f"serve-{self.port}.log"
        with self.log.open("wb") as out:
            self.proc = subprocess.Popen(
                cmd, env=env, cwd=REPO_ROOT, stdout=out, stderr=subprocess.STDOUT
            )
        self.http = httpx.Client(base_url=self.url, timeout=10, headers=OP)
        self._wait_up()

    def _wait_up(self) -> None:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            assert self.proc.poll() is None, self.log.read_text()
            try:
                if self.http.get("/api/state").status_code == 200:
                    return
            except httpx.TransportError:
                time.sleep(0.2)
        raise AssertionError("server did not start")

    def start_run(self) -> int:
        assert self.http.post("/api/lease", json={}).status_code == 200
        assert self.http.post("/api/robot", json={"x": 60, "y": 60}).status_code == 200
        assert self.http.put("/api/targets", json={"points": [[1900, 1900]]}).is_success
        r = self.http.post("/api/runs", json={})
        assert r.status_code == 201, r.text
        return int(r.json()["run_id"])

    def committed_rows(self, run_id: int, at_least: int) -> int:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            n = int(self.http.get(f"/api/runs/{run_id}").json()["n_telemetry"])
            if n >= at_least:
                return n
            time.sleep(0.1)
        raise AssertionError("telemetry did not arrive")

    def stop(self, sig: signal.Signals) -> int:
        self.http.close()
        self.proc.send_signal(sig)
        code = self.proc.wait(20)
        self.output = self.log.read_text()
        return code


@pytest.fixture
def data(tmp_path: Path) -> Iterator[Path]:
    yield tmp_path


def test_sigkill_mid_run_then_restart_marks_run_interrupted(data: Path) -> None:
    server = Server(data)
    run_id = server.start_run()
    committed = server.committed_rows(run_id, at_least=20)
    server.stop(signal.SIGKILL)

    again = Server(data)
    try:
        run = again.http.get(f"/api/runs/{run_id}").json()
        assert (run["status"], run["reason"]) == ("fail", "interrupted")
        assert run["n_telemetry"] >= committed
        csv_rows = again.http.get(f"/api/runs/{run_id}/telemetry.csv").text.strip().splitlines()
        assert len(csv_rows) - 1 == run["n_telemetry"]
        kinds = [e["kind"] for e in again.http.get(f"/api/runs/{run_id}/events").json()]
        assert kinds[-1] == "run_interrupted" and "run_started" in kinds
        second = again.start_run()
        again.committed_rows(second, at_least=5)
    finally:
        code = again.stop(signal.SIGTERM)
    assert code in (0, -signal.SIGTERM), again.output  # uvicorn re-raises SIGTERM after exit
    assert "Application shutdown complete" in again.output
    store = Store(data / "parkour.sqlite3")
    run = store.get_run(second)
    assert run is not None and (run["status"], run["reason"]) == ("abort", "shutdown")
    assert "shutdown" in [e.kind for e in store.events()]
    store.close()


def test_serve_refuses_public_bind_without_token(tmp_path: Path) -> None:
    env = os.environ | {"PYTHONPATH": str(REPO_ROOT)}
    env.pop("PARKOUR_TOKEN", None)
    cmd = [*PARKOUR, "serve", "--host", "0.0.0.0", "--data-dir", str(tmp_path)]
    out = subprocess.run(cmd, env=env, cwd=REPO_ROOT, capture_output=True, text=True, timeout=60)
    assert out.returncode == 2
    assert "refusing to bind 0.0.0.0: set PARKOUR_TOKEN" in out.stderr
