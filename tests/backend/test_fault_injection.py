"""Issue 13's acceptance test: every blocker at once on the sim rig, served by a real uvicorn
on 127.0.0.1 (``ws=AbortableWebSockets``, as ``parkour serve`` runs it).

The scenario is shared with ``parkour bench safety`` (:mod:`benchmarks._served`,
:mod:`benchmarks._blockers`); here it runs on the test rig (the oracle pipeline).  The
blockers: a full disk (a real ``SQLITE_FULL`` and ``ENOSPC`` from the frame archive), another
connection holding the database's write lock, a ``/ws`` ping flood and a CSV export (both from
a child process, so their client side costs the server's interpreter nothing), and
:data:`STALLED_CLIENTS` real TCP ``/ws`` clients that do the handshake and never read again, so
the server's send buffers fill.  Then, each bound of the issue is asserted:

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
``parkour bench safety``."""

from __future__ import annotations

import statistics
import time
from contextlib import ExitStack
from pathlib import Path

import httpx
import pytest

from backend.rig import Rig
from backend.settings import Settings
from benchmarks._blockers import EXPORT_ROWS, Blockers
from benchmarks._served import (
    CAMERA_FPS,
    OP,
    STALL_S,
    STALLED_CLIENTS,
    at_fps,
    cycles_during,
    db_runs,
    db_seqs,
    insert_run,
    p99,
    poll,
    press_estop,
    served,
    start_run,
    watch_zero,
)
from hardware.sim.coils import SimCoils
from tests.backend.fakes import GOAL, START, make_rig, small_world

FRAMES = 600  # cycles per window: its p99 is the 6th largest, not one scheduler hiccup
FREEZE_MS = 1000.0  # an E-stop or a loop cycle this long is a freeze, not a slow machine
ESTOP_WAIT_S = 10.0  # an unanswered E-stop fails the test after this, not after the timeout


def oracle_rig(settings: Settings) -> Rig:
    """The test rig (oracle pipeline) on the small test world, its camera at CAMERA_FPS."""
    return make_rig(settings, at_fps(small_world(), CAMERA_FPS))


@pytest.mark.slow
@pytest.mark.timeout(480)  # a freeze bound: 31–92 s at load 14–22 on 2 cores, 150+ s at load 20+
def test_every_blocker_at_once(tmp_path: Path) -> None:
    at = {"start": time.monotonic()}
    with ExitStack() as stack:
        address, svc = stack.enter_context(served(tmp_path, oracle_rig))
        http = stack.enter_context(httpx.Client(base_url=f"http://{address}", headers=OP))
        url = f"http://{address}"
        pressing = stack.enter_context(httpx.Client(base_url=url, timeout=ESTOP_WAIT_S))
        old = insert_run(svc.store, EXPORT_ROWS)
        run_id = start_run(http, START, [GOAL, (70.0, 70.0)])
        blockers = Blockers(
            stack, address, svc, old
        )  # imported and waiting before the quiet window
        at["quiet"] = time.monotonic()
        quiet = cycles_during(svc, FRAMES)
        assert svc.store.sync(30)
        before = db_seqs(svc.store.path, run_id)
        assert len(before) >= FRAMES

        # -- every blocker at once --------------------------------------------------------
        at["faults"] = time.monotonic()
        blockers.fill_disk()  # the disk is full first (the store has failed on it)
        blockers.lock()  # then a backup tool takes the write lock
        at["connect"] = time.monotonic()
        blockers.stall()
        at["stalled"] = time.monotonic()
        blockers.attack()  # then the ping flood and the CSV export start
        busy = cycles_during(svc, FRAMES)
        status = svc.runner.status
        assert status.state == "running" and status.run_id == run_id and not status.recording_ok
        # all held the while, unless the window outlasted their send timeout (a slow machine)
        early = time.monotonic() - at["connect"] < STALL_S
        assert blockers.stalled() or not early, "a stalled client let go before its send timeout"

        # -- the E-stop, pressed over HTTP by a viewer -------------------------------------
        at["estop"] = time.monotonic()
        with watch_zero(svc) as zeroed:
            try:
                press = press_estop(pressing, zeroed)
            except httpx.TimeoutException as exc:
                raise AssertionError(f"E-stop unanswered after {ESTOP_WAIT_S:g} s") from exc
        r = press.response
        assert r.status_code == 200 and r.json() == {"estop": True} and zeroed
        coils = svc.rig.coils
        assert isinstance(coils, SimCoils) and coils.last_command.is_off

        # -- the server drops the stalled clients after its send timeout --------------------
        blockers.stop_attack()  # the flood stops; the export runs to its end
        poll(blockers.gone, 30)
        at["gone"] = time.monotonic()

        # -- the blockers go away ---------------------------------------------------------
        at["clear"] = time.monotonic()
        blockers.clear()
        assert svc.store.sync(60)
        poll(lambda: svc.runner.status.recording_ok, timeout=30)
        run = poll(
            lambda: (x := http.get(f"/api/runs/{run_id}").json())["status"] != "running" and x
        )
        rows, after = db_runs(svc.store.path), db_seqs(svc.store.path, run_id)
        attack = blockers.counts()
        poll(lambda: svc.broadcaster.connections == 0 and not svc.broadcaster.clients, 30)
        status = svc.runner.status
        at["checked"] = time.monotonic()
    at["end"] = time.monotonic()

    latch_ms, answer_ms = press.latch_ms, press.answer_ms
    assert latch_ms is not None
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
    assert set(rows) == {old, run_id}
    assert (rows[run_id]["status"], rows[run_id]["reason"]) == ("abort", "E-stop")
    for row in rows.values():
        assert row["status"] in ("success", "abort", "fail") and row["ended_at"] is not None
        assert row["ended_at"] >= row["started_at"]
    assert set(before) <= set(after)  # every row filed before the faults is still there
