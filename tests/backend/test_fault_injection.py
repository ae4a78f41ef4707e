"""Issue 13's acceptance test: every blocker at once on the sim rig, served by a real uvicorn
on 127.0.0.1 (``ws=AbortableWebSockets``, as ``parkour serve`` runs it).

The blockers: a full disk (a real ``SQLITE_FULL`` and ``ENOSPC`` from the frame archive),
another process holding the database's write lock, a ``/ws`` ping flood and a CSV export
(both from a child process, so their client side costs the server's interpreter nothing),
and :data:`STALLED_CLIENTS` real TCP ``/ws`` clients that do the handshake and never read
again, so the server's send buffers fill.  Then, each bound of the issue is asserted:

* the E-stop, pressed over HTTP while the write lock is held and the disk is full, is
  answered, latched and the coils are at zero (timed at the coil driver's zero command);
* the loop does not freeze: with every blocker, it keeps at least a third of its quiet rate
  and no cycle lasts :data:`FREEZE_MS` (the defects this test guards against froze it for
  9–37 s);
* no run is left in a wrong state once the faults clear: the database's run rows and the
  runner agree, and every ended run has an exit status and ``ended_at``;
* every telemetry row filed before the faults is still in the database;

and the server resets every stalled client after its send timeout.  The figures are printed
(``pytest -s``).

The bounds on time here are freeze detectors, far from the targets, so that a busy CI machine
cannot fail them; the targets themselves (E-stop ≤ 100 ms, loop p99 ≤ 2× quiet) are figures of
``parkour bench faults``."""

from __future__ import annotations

import dataclasses
import errno
import json
import socket
import sqlite3
import statistics
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from pathlib import Path
from typing import Any

import httpx
import pytest

from backend.recording import frame_archive
from backend.service import create_app
from backend.service.core import Service
from backend.service.ws import AbortableWebSockets
from backend.settings import Settings
from hardware.sim.coils import SimCoils
from tests.backend.fakes import GOAL, START, make_rig, small_world
from tests.backend.service.support import poll, uvicorn_in_thread
from tests.backend.service.test_exports import insert_run
from tests.backend.support import fill_the_disk, space_comes_back

STALLED_CLIENTS = 200
EXPORT_ROWS = 30_000
CAMERA_FPS = 100.0  # the test rig's camera: a window of FRAMES cycles lasts 6 s
FRAMES = 600  # cycles per window: its p99 is the 6th largest, not one scheduler hiccup
STALL_S = 12.0  # the server's send timeout: longer than the faulty window, so none goes early
FREEZE_MS = 1000.0  # an E-stop or a loop cycle this long is a freeze, not a slow machine
ESTOP_WAIT_S = 10.0  # an unanswered E-stop fails the test after this, not after the timeout
OP = {"X-Client-Id": "op1"}
ESTABLISHED = "01"
OPEN_STATES = {"01", "04", "05", "06", "08", "09", "0B"}  # /proc/net/tcp: not yet gone

# The ping flood and the CSV export, from a child process: "ready" once imported, starts on one
# line of stdin, stops flooding on the next and prints its counts as one JSON line.  The
# flooder is the cheapest client there is (a raw socket writing pre-masked ping frames, never
# reading), so the server does all the work; closed, it reconnects at once (and is refused:
# its address is barred from /ws for a while).
ATTACKER = r"""
import asyncio, json, os, socket, sys, threading
import httpx

address, run_id = sys.argv[1], int(sys.argv[2])
host, port = address.split(":")
HANDSHAKE = (f"GET /ws HTTP/1.1\r\nHost: {address}\r\nUpgrade: websocket\r\n"
             "Connection: Upgrade\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n"
             "Sec-WebSocket-Version: 13\r\n\r\n").encode()
PING, MASK = b'{"op": "ping"}', os.urandom(4)
FRAME = bytes([0x81, 0x80 | len(PING)]) + MASK + bytes(b ^ MASK[i % 4] for i, b in enumerate(PING))
counts = {"sent": 0, "closed": 0, "refused": 0, "lines": 0}
stop = threading.Event()

def flood():
    blob = FRAME * 1000
    while not stop.is_set():
        try:
            s = socket.create_connection((host, int(port)), timeout=30)
            s.sendall(HANDSHAKE)
            if s.recv(12) != b"HTTP/1.1 101":
                raise ConnectionRefusedError("no upgrade")
        except OSError:  # barred: reset before its handshake was parsed
            counts["refused"] += 1
            continue
        with s:
            s.settimeout(1.0)  # the server stopped reading: go again
            try:
                while not stop.is_set():
                    s.sendall(blob)
                    counts["sent"] += 1000
            except OSError:
                counts["closed"] += 1

async def export():
    async with httpx.AsyncClient(base_url=f"http://{address}", timeout=120) as http:
        async with http.stream("GET", f"/api/runs/{run_id}/telemetry.csv") as r:
            async for text in r.aiter_text():
                counts["lines"] += text.count("\n")

print("ready", flush=True)
sys.stdin.readline()
flooder = threading.Thread(target=flood, daemon=True)
flooder.start()
exporter = threading.Thread(target=lambda: asyncio.run(export()), daemon=True)
exporter.start()
sys.stdin.readline()
stop.set()
flooder.join(60)
exporter.join(120)
print(json.dumps(counts), flush=True)
"""


def p99(xs: list[float]) -> float:
    return statistics.quantiles(xs, n=100)[98]


@dataclasses.dataclass(frozen=True)
class Window:
    """``n`` consecutive loop cycles: their times [ms] and the wall time they spanned [s]."""

    cycle_ms: list[float]
    wall_s: float

    @property
    def fps(self) -> float:
        return len(self.cycle_ms) / self.wall_s


def cycles_during(svc: Service, n: int) -> Window:
    """The next ``n`` loop cycles (waits on the loop's own progress)."""
    start, t0 = len(svc.runner.cycle_ms), time.monotonic()
    poll(lambda: len(svc.runner.cycle_ms) >= start + n, timeout=60)
    return Window(list(svc.runner.cycle_ms)[start : start + n], time.monotonic() - t0)


@contextmanager
def served(tmp: Path) -> Iterator[tuple[str, Service]]:
    settings = Settings(
        data_dir=tmp, frontend_dir=tmp / "none", record_video=False,
        lease_ttl_s=3600,  # the test's operator sends no heartbeat: the run must not pause
        ws_max_clients=STALLED_CLIENTS + 16, ws_send_timeout_s=STALL_S,
    )  # fmt: skip
    world = small_world()
    world.robot.scale = dataclasses.replace(world.robot.scale, dt_s=1 / CAMERA_FPS)
    app = create_app(settings, make_rig(settings, world))
    ws = {
        "ws": AbortableWebSockets.for_settings(settings),
        "ws_max_size": settings.ws_max_message_bytes,
    }
    with uvicorn_in_thread(app, **ws) as address:
        yield address, app.state.service


def start_run(http: httpx.Client) -> int:
    """Lease, robot, two targets visited in a loop (so the run never ends by itself), run."""
    assert http.post("/api/lease", json={}).status_code == 200
    params = http.get("/api/params").json()
    assert http.put("/api/params", json={**params, "loop_targets": True}).is_success
    assert http.post("/api/robot", json={"x": START[0], "y": START[1]}).is_success
    for x, y in (GOAL, (70.0, 70.0)):
        assert http.post("/api/targets", json={"x": x, "y": y}).status_code == 200
    r = http.post("/api/runs", json={})
    assert r.status_code == 201, r.text
    run_id: int = r.json()["run_id"]
    return run_id


def stalled_client(address: str) -> socket.socket:
    """A ``/ws`` client that does the handshake over TCP, then never reads again."""
    host, port = address.split(":")
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    sock.settimeout(10)
    sock.connect((host, int(port)))
    sock.sendall(
        f"GET /ws HTTP/1.1\r\nHost: {address}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
        "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n".encode()
    )
    assert sock.recv(12) == b"HTTP/1.1 101"
    return sock


def server_ends(server_port: int, client_ports: set[int]) -> dict[int, tuple[str, int]]:
    """client port → (TCP state, bytes in the send queue) of the server's end, /proc/net/tcp."""
    ends = {}
    for line in Path("/proc/net/tcp").read_text().splitlines()[1:]:
        fields = line.split()
        local, remote = int(fields[1].split(":")[1], 16), int(fields[2].split(":")[1], 16)
        if local == server_port and remote in client_ports:
            ends[remote] = (fields[3], int(fields[4].split(":")[0], 16))
    return ends


def all_stalled(ends: dict[int, tuple[str, int]], n: int) -> bool:
    return len(ends) == n and all(s == ESTABLISHED and queued > 0 for s, queued in ends.values())


def watch_zero(svc: Service, monkeypatch: pytest.MonkeyPatch) -> list[float]:
    """Timestamps (perf_counter) of the coil driver's zero commands issued with the E-stop
    latched: the first one is when the E-stop has taken effect."""
    coils, runner = svc.rig.coils, svc.runner
    assert isinstance(coils, SimCoils)
    original, stamps = coils.zero, []

    def zero() -> None:
        original()
        if runner.status.estop:
            stamps.append(time.perf_counter())

    monkeypatch.setattr(coils, "zero", zero)
    return stamps


def attacker(stack: ExitStack, address: str, run_id: int) -> subprocess.Popen[str]:
    proc = subprocess.Popen(
        [sys.executable, "-c", ATTACKER, address, str(run_id)],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    stack.callback(reap, proc)
    assert proc.stdout is not None and proc.stdout.readline() == "ready\n"
    return proc


def reap(proc: subprocess.Popen[str]) -> None:
    if proc.poll() is None:
        proc.kill()
    proc.wait(10)
    for pipe in (proc.stdin, proc.stdout):
        if pipe is not None:
            pipe.close()


def order(proc: subprocess.Popen[str]) -> None:
    assert proc.stdin is not None
    proc.stdin.write("\n")
    proc.stdin.flush()


def db_runs(db_path: Path) -> dict[int, dict[str, Any]]:
    """The committed run rows, read from the file by a connection of our own."""
    db = sqlite3.connect(f"file:{db_path}?mode=ro", uri=True)
    db.row_factory = sqlite3.Row
    try:
        return {r["id"]: dict(r) for r in db.execute("SELECT * FROM runs")}
    finally:
        db.close()


def db_seqs(db_path: Path, run_id: int) -> list[int]:
    db = sqlite3.connect(f"file:{db_path}?mode=ro", uri=True)
    try:
        query = "SELECT seq FROM telemetry WHERE run_id=? ORDER BY seq"
        return [seq for (seq,) in db.execute(query, (run_id,))]
    finally:
        db.close()


def _enospc(fd: Any, data: bytes) -> None:
    raise OSError(errno.ENOSPC, "No space left on device")


@pytest.mark.slow
@pytest.mark.timeout(90)  # 42 s measured at load average 13 on 2 cores (aim: 30 s)
def test_every_blocker_at_once(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    at = {"start": time.monotonic()}
    with ExitStack() as stack:
        address, svc = stack.enter_context(served(tmp_path))
        server_port = int(address.split(":")[1])
        http = stack.enter_context(httpx.Client(base_url=f"http://{address}", headers=OP))
        url = f"http://{address}"
        pressing = stack.enter_context(httpx.Client(base_url=url, timeout=ESTOP_WAIT_S))
        insert_run(svc.store.path, 900, EXPORT_ROWS)
        run_id = start_run(http)
        proc = attacker(stack, address, 900)  # imported and waiting before the quiet window
        at["quiet"] = time.monotonic()
        quiet = cycles_during(svc, FRAMES)
        assert svc.store.sync(30)
        before = db_seqs(svc.store.path, run_id)
        assert len(before) >= FRAMES

        # -- every blocker at once --------------------------------------------------------
        at["faults"] = time.monotonic()
        fill_the_disk(svc.store)
        monkeypatch.setattr(frame_archive, "_write_all", _enospc)
        blocker = sqlite3.connect(svc.store.path, timeout=30, isolation_level=None)
        stack.callback(blocker.close)
        poll(lambda: svc.store.health.failures > 0, timeout=30)  # the disk is full first
        blocker.execute("BEGIN EXCLUSIVE")  # then a backup tool takes the write lock
        at["connect"] = time.monotonic()
        stalled = [stack.enter_context(stalled_client(address)) for _ in range(STALLED_CLIENTS)]
        ports = {s.getsockname()[1] for s in stalled}
        poll(lambda: all_stalled(server_ends(server_port, ports), STALLED_CLIENTS), 30)
        at["stalled"] = time.monotonic()
        order(proc)  # then the ping flood and the CSV export start
        busy = cycles_during(svc, FRAMES)
        status = svc.runner.status
        assert status.state == "running" and status.run_id == run_id and not status.recording_ok
        assert all_stalled(server_ends(server_port, ports), STALLED_CLIENTS)  # all the while

        # -- the E-stop, pressed over HTTP by a viewer -------------------------------------
        at["estop"] = time.monotonic()
        zeroed = watch_zero(svc, monkeypatch)
        pressed = time.perf_counter()
        try:
            r = pressing.post("/api/estop", headers={"X-Client-Id": "viewer"})
        except httpx.TimeoutException as exc:
            raise AssertionError(f"E-stop unanswered after {ESTOP_WAIT_S:g} s") from exc
        answered = time.perf_counter()
        assert r.status_code == 200 and r.json() == {"estop": True} and zeroed
        coils = svc.rig.coils
        assert isinstance(coils, SimCoils) and coils.last_command.is_off

        # -- the server drops the stalled clients after its send timeout --------------------
        order(proc)  # the flood stops; the export runs to its end
        poll(
            lambda: not {st for st, _ in server_ends(server_port, ports).values()} & OPEN_STATES, 30
        )
        at["gone"] = time.monotonic()

        # -- the blockers go away ---------------------------------------------------------
        at["clear"] = time.monotonic()
        blocker.execute("ROLLBACK")
        space_comes_back(svc.store)
        monkeypatch.undo()
        assert svc.store.sync(60)
        poll(lambda: svc.runner.status.recording_ok, timeout=30)
        run = poll(
            lambda: (x := http.get(f"/api/runs/{run_id}").json())["status"] != "running" and x
        )
        rows, after = db_runs(svc.store.path), db_seqs(svc.store.path, run_id)
        out, _ = proc.communicate(timeout=60)
        attack = json.loads(out.splitlines()[-1])
        poll(lambda: svc.broadcaster.connections == 0 and not svc.broadcaster.clients, 30)
        status = svc.runner.status
        at["checked"] = time.monotonic()
    at["end"] = time.monotonic()

    latch_ms, answer_ms = (zeroed[0] - pressed) * 1e3, (answered - pressed) * 1e3
    print(
        "\nphases [s]: " + ", ".join(f"{k} {v - at['start']:.1f}" for k, v in at.items()),
        f"\n{STALLED_CLIENTS} stalled /ws clients: stalled {at['stalled'] - at['connect']:.1f} s "
        f"after the first connect, all reset after {at['gone'] - at['connect']:.1f} s "
        f"(send timeout {STALL_S:g} s)",
        f"\nE-stop over HTTP: latched and coils zeroed {latch_ms:.1f} ms after the request, "
        f"answered in {answer_ms:.1f} ms",
        f"\nloop over {FRAMES} cycles at {CAMERA_FPS:g} fps, quiet → with every blocker: "
        f"p99 {p99(quiet.cycle_ms):.2f} → {p99(busy.cycle_ms):.2f} ms "
        f"({p99(busy.cycle_ms) / p99(quiet.cycle_ms):.2f}×), max {max(quiet.cycle_ms):.2f} → "
        f"{max(busy.cycle_ms):.2f} ms, median {statistics.median(quiet.cycle_ms):.2f} → "
        f"{statistics.median(busy.cycle_ms):.2f} ms, rate {quiet.fps:.1f} → {busy.fps:.1f} fps",
        f"\nping flood {attack['sent']} frames, {attack['closed']} connection(s) cut, "
        f"{attack['refused']} reconnections refused; export "
        f"{attack['lines'] - 1} rows; {svc.store.health.dropped} items dropped; "
        f"{len(before)} rows filed before the faults",
    )
    assert latch_ms < FREEZE_MS
    assert max(busy.cycle_ms) < FREEZE_MS and busy.fps >= quiet.fps / 3
    assert at["gone"] - at["stalled"] < STALL_S + 10  # reset by the send timeout, not by the test
    assert attack["closed"] >= 1 and attack["refused"] >= 1
    assert attack["lines"] == EXPORT_ROWS + 1
    # no run in a wrong state: the runner is idle and latched, and the rows say so too
    assert (status.state, status.run_id, status.estop) == ("idle", None, True)
    assert (run["status"], run["reason"], run["recording"]) == ("abort", "E-stop", "degraded")
    assert set(rows) == {900, run_id}
    assert (rows[run_id]["status"], rows[run_id]["reason"]) == ("abort", "E-stop")
    for row in rows.values():
        assert row["status"] in ("success", "abort", "fail") and row["ended_at"] is not None
        assert row["ended_at"] >= row["started_at"]
    assert set(before) <= set(after)  # every row filed before the faults is still there
