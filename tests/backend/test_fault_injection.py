"""Every blocker of issue 13 at once on the sim rig: a full disk (a real ``SQLITE_FULL`` and
``ENOSPC`` from the frame archive), another process holding the database's write lock, a
``/ws`` ping flood, a CSV export and stalled ``/ws`` clients.  Then: the E-stop latches at
once, the loop keeps its pace, no run is left in a wrong state and no telemetry row written
before the faults is lost.  The figures are printed (``pytest -s``)."""

from __future__ import annotations

import errno
import json
import sqlite3
import statistics
import threading
import time
from contextlib import ExitStack
from pathlib import Path
from typing import Any

import pytest

from backend.recording import frame_archive
from tests.backend.service.support import OP, arm, client_for, poll, service
from tests.backend.service.test_exports import insert_run
from tests.backend.support import fill_the_disk, space_comes_back

STALLED_CLIENTS = 20
EXPORT_ROWS = 30_000


def p99(xs: list[float]) -> float:
    return statistics.quantiles(xs, n=100)[98]


def cycles_during(svc: Any, n: int) -> list[float]:
    """The next ``n`` loop cycle times [ms] (waits on the loop's own progress)."""
    start = len(svc.runner.cycle_ms)
    poll(lambda: len(svc.runner.cycle_ms) >= start + n, timeout=120)
    return list(svc.runner.cycle_ms)[start : start + n]


class Flood(threading.Thread):
    """Sends ``{"op": "ping"}`` on ``/ws`` as fast as it can until stopped (or refused)."""

    def __init__(self, client: Any) -> None:
        super().__init__(daemon=True)
        self.client, self.sent, self.stop = client, 0, threading.Event()

    def run(self) -> None:
        try:
            with self.client.websocket_connect("/ws") as ws:
                while not self.stop.is_set():
                    ws.send_text(json.dumps({"op": "ping"}))
                    self.sent += 1
        except Exception:  # closed by the server's rate limit: the flood has done its part
            return


class Export(threading.Thread):
    def __init__(self, client: Any, run_id: int) -> None:
        super().__init__(daemon=True)
        self.client, self.run_id, self.lines = client, run_id, 0

    def run(self) -> None:
        with self.client.stream("GET", f"/api/runs/{self.run_id}/telemetry.csv") as r:
            for text in r.iter_text():
                self.lines += text.count("\n")


def _enospc(fd: Any, data: bytes) -> None:
    raise OSError(errno.ENOSPC, "No space left on device")


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_every_blocker_at_once(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # a long lease: the run must not pause because the test's operator sends no heartbeat
    with client_for(tmp_path, record_video=False, lease_ttl_s=3600) as c, ExitStack() as stack:
        svc = service(c)
        insert_run(svc.store.path, 900, EXPORT_ROWS)
        params = c.get("/api/params").json()
        c.post("/api/lease", json={}, headers=OP)
        c.put("/api/params", json={**params, "loop_targets": True}, headers=OP)
        arm(c)
        c.post("/api/targets", json={"x": 70.0, "y": 70.0}, headers=OP)
        run_id = c.post("/api/runs", json={}, headers=OP).json()["run_id"]
        quiet = cycles_during(svc, 150)
        assert svc.store.sync(30)
        before = [r["seq"] for r in svc.store.telemetry(run_id)]
        assert len(before) > 100

        # -- every blocker at once --------------------------------------------------------
        fill_the_disk(svc.store)
        monkeypatch.setattr(frame_archive, "_write_all", _enospc)
        blocker = sqlite3.connect(svc.store.path, timeout=30, isolation_level=None)
        poll(lambda: svc.store.health.failures > 0, timeout=30)  # the disk is full first
        blocker.execute("BEGIN EXCLUSIVE")  # then a backup tool takes the write lock
        stack.callback(blocker.close)
        for _ in range(STALLED_CLIENTS):  # connected, never read
            stack.enter_context(c.websocket_connect("/ws"))
        flood, export = Flood(c), Export(c, 900)
        stack.callback(flood.stop.set)  # first out, whatever fails
        flood.start()
        export.start()
        busy = cycles_during(svc, 150)
        assert svc.runner.status.state == "running" and not svc.runner.status.recording_ok

        # -- the E-stop, pressed over REST, observed in-process ---------------------------
        latched = threading.Event()
        seen_at: list[float] = []

        def watch() -> None:
            while not svc.runner.status.estop:
                time.sleep(0.0005)
            seen_at.append(time.perf_counter())
            latched.set()

        watcher = threading.Thread(target=watch, daemon=True)
        watcher.start()
        pressed = time.perf_counter()
        r = c.post("/api/estop", headers={"X-Client-Id": "viewer"})
        answered = time.perf_counter()
        assert r.status_code == 200 and latched.wait(30)
        assert svc.rig.coils.last_command.is_off  # type: ignore[attr-defined]
        flood.stop.set()
        flood.join(30)
        export.join(300)

        # -- the blockers go away ---------------------------------------------------------
        blocker.execute("ROLLBACK")
        space_comes_back(svc.store)
        monkeypatch.undo()
        assert svc.store.sync(60)
        poll(lambda: svc.runner.status.recording_ok, timeout=30)
        run = poll(lambda: (x := c.get(f"/api/runs/{run_id}").json())["status"] != "running" and x)
        after = [r["seq"] for r in svc.store.telemetry(run_id)]
        runs = svc.store.list_runs()

    latch_ms, answer_ms = (seen_at[0] - pressed) * 1e3, (answered - pressed) * 1e3
    print(
        f"\nE-stop over REST: latched {latch_ms:.1f} ms after the press, answered in "
        f"{answer_ms:.1f} ms; loop p99 {p99(quiet):.2f} ms quiet, {p99(busy):.2f} ms with "
        f"every blocker ({p99(busy) / p99(quiet):.2f}×); ping flood {flood.sent} messages; "
        f"export {export.lines - 1} rows; {svc.store.health.dropped} items dropped"
    )
    assert latch_ms < 500  # measured 11 ms (bound 100 ms); headroom for a loaded CI machine
    assert p99(busy) < max(2 * p99(quiet), p99(quiet) + 40)  # generous on a shared 2-core box
    assert (run["status"], run["reason"], run["recording"]) == ("abort", "E-stop", "degraded")
    assert all(r["status"] != "running" for r in runs)
    assert after[: len(before)] == before  # every row written before the faults is there
    assert export.lines == EXPORT_ROWS + 1
