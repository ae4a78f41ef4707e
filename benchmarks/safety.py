"""``parkour bench safety``: the safety timing targets, on the simulated rig with every blocker.

The app serves the product sim rig (a 400×300 px open field, its camera at 100 fps, the
settings' pipeline) from a real uvicorn on 127.0.0.1, as ``parkour serve`` does; the scenario
is :mod:`benchmarks._blockers`, the one ``tests/backend/test_fault_injection.py`` asserts on.
A run visits two targets in a loop.  The bench measures, in one go:

* the loop: ``--frames`` cycles quiet, then ``--frames`` cycles with every blocker at once
  (a full disk, another connection holding the database's write lock, ``--clients`` stalled
  TCP ``/ws`` clients, a ``/ws`` ping flood and a CSV export, over and over, of an old run of
  ``--export-rows`` rows): cycle time p50 / p99 / max [ms], busy / quiet ratios, rate [fps];
* the E-stop, with the blockers still held: ``--presses`` presses over HTTP by a viewer
  (cleared, and a new run started, between presses): request → the coil driver's zero with
  the E-stop latched (*latched*) and request → answer (*answered*) [ms];
* the deadman, once the blockers are gone: a manual run, ``--refreshes`` manual commands each
  left to expire: refresh → the watchdog's zero [ms].

Targets: E-stop ≤ 100 ms, latched and answered, every press (issue 13); loop p99 with every
blocker ≤ 2× its quiet p99 (issue 13); the deadman's zero ≤ ``DEADMAN_S`` = 150 ms after the
refresh, every command (issue 17).  The exit status is 0 when the bench ran, whatever the
figures; with ``--check`` it is 1 when a target is missed.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import tempfile
from contextlib import ExitStack
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from benchmarks._served import Press

HELP = "E-stop, loop and deadman timing with every blocker at once (issue 13 targets)"
STALL_HOLD_S = 300.0  # the server's send timeout here: the stalled clients stay for the bench
FULL = {"frames": 600, "presses": 20, "refreshes": 20, "clients": 200, "export_rows": 30_000}
QUICK = {"frames": 100, "presses": 3, "refreshes": 3, "clients": 20, "export_rows": 2_000}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--quick", action="store_true", help="small settings (a smoke run)")
    parser.add_argument("--frames", type=int, help="loop cycles per window (default 600)")
    parser.add_argument("--presses", type=int, help="E-stop presses (default 20)")
    parser.add_argument("--refreshes", type=int, help="manual commands left to expire (20)")
    parser.add_argument("--clients", type=int, help="stalled /ws clients (default 200)")
    parser.add_argument("--export-rows", type=int, help="rows of the exported run (30000)")
    parser.add_argument("--seed", type=int, default=0, help="sim scene seed")
    parser.add_argument("--estop-target-ms", type=float, default=100.0, help="E-stop target")
    parser.add_argument("--loop-ratio-target", type=float, default=2.0, help="busy/quiet p99")
    parser.add_argument("--deadman-target-ms", type=float, help="default DEADMAN_S (150 ms)")
    parser.add_argument("--check", action="store_true", help="exit 1 when a target is missed")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def run(args: argparse.Namespace) -> int:
    from backend.cli.errors import UsageError
    from backend.loop.safety import DEADMAN_S

    default = QUICK if args.quick else FULL
    sizes = {k: default[k] if getattr(args, k) is None else getattr(args, k) for k in FULL}
    if not (10 <= sizes["frames"] <= 100_000 and 1 <= sizes["presses"] <= 1000):
        raise UsageError("need 10 ≤ --frames ≤ 100000 and 1 ≤ --presses ≤ 1000")
    if not (1 <= sizes["refreshes"] <= 1000 and 1 <= sizes["clients"] <= 1000):
        raise UsageError("need 1 ≤ --refreshes ≤ 1000 and 1 ≤ --clients ≤ 1000")
    if not 1 <= sizes["export_rows"] <= 1_000_000:
        raise UsageError("need 1 ≤ --export-rows ≤ 1000000")
    deadman_ms = args.deadman_target_ms if args.deadman_target_ms is not None else DEADMAN_S * 1e3
    targets = {
        "estop_ms": args.estop_target_ms, "loop_p99_ratio": args.loop_ratio_target,
        "deadman_ms": deadman_ms,
    }  # fmt: skip
    load = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        result = measure(Path(tmp), sizes, args.seed)
    result["load_average"] = [load, os.getloadavg()[0]]
    result["targets"] = targets
    result["verdicts"] = verdicts(result, targets)
    print(json.dumps(result) if args.json else report(result))
    return exit_code(result, args.check)


def measure(tmp: Path, sizes: dict[str, int], seed: int = 0) -> dict[str, Any]:
    """Serve the sim rig in ``tmp`` and take every figure (see the module docstring)."""
    import httpx

    from benchmarks import _served as scenario
    from benchmarks._blockers import Blockers

    with ExitStack() as stack:
        address, svc = stack.enter_context(
            scenario.served(tmp, stalled=sizes["clients"], stall_s=STALL_HOLD_S, sim_seed=seed)
        )
        url = f"http://{address}"
        http = stack.enter_context(httpx.Client(base_url=url, headers=scenario.OP, timeout=30))
        viewer = stack.enter_context(httpx.Client(base_url=url, timeout=30))
        old = scenario.insert_run(svc.store, sizes["export_rows"])
        start, goal = scenario.start_and_goal(svc)
        scenario.start_run(http, start, [goal, start])
        blockers = Blockers(stack, address, svc, old, sizes["clients"], repeat=True)
        quiet = scenario.cycles_during(svc, sizes["frames"])
        blockers.all()
        busy = scenario.cycles_during(svc, sizes["frames"])
        presses = estop_presses(svc, http, viewer, sizes["presses"])
        held = blockers.stalled()
        blockers.stop_attack()
        blockers.clear()
        blockers.hang_up()
        attack = blockers.counts()  # once the export in progress has ended
        dropped = svc.store.health.dropped
        scenario.poll(lambda: svc.broadcaster.connections == 0, 30, "the /ws clients to go")
        deadman = deadman_zeroes(svc, http, sizes["refreshes"])
    return {
        "rig": {"frame": list(svc.rig.frame_size), "camera_fps": svc.rig.fps,
                "pipeline": svc.rig.settings.pipeline},
        "sizes": sizes,
        "estop_latch_ms": stats([p.latch_ms for p in presses if p.latch_ms is not None]),
        "estop_answer_ms": stats([p.answer_ms for p in presses]),
        "loop_quiet_ms": stats(quiet.cycle_ms) | {"fps": quiet.fps},
        "loop_busy_ms": stats(busy.cycle_ms) | {"fps": busy.fps},
        "deadman_ms": stats(deadman),
        "blockers": attack | {"stalled_held": held, "store_dropped": dropped},
    }  # fmt: skip


def estop_presses(svc: Any, http: Any, viewer: Any, n: int) -> list[Press]:
    """``n`` E-stop presses by a viewer during a run, with the blockers held; between presses
    the operator clears the E-stop and starts a new run (and the loop runs a few cycles)."""
    from benchmarks import _served as scenario

    presses = []
    with scenario.watch_zero(svc) as zeroes:
        for i in range(n):
            if i:
                assert http.post("/api/estop/clear").status_code == 200
                scenario.select_robot(http, svc)
                scenario.run(http)
                scenario.cycles_during(svc, 5)
            press = scenario.press_estop(viewer, zeroes, wait_s=10.0)
            if press.response.status_code != 200 or press.latch_ms is None:
                raise RuntimeError(f"the E-stop was not latched: {press.response.text}")
            presses.append(press)
    return presses


def deadman_zeroes(svc: Any, http: Any, n: int) -> list[float]:
    """In a manual run, ``n`` commands each left to expire: refresh → watchdog zero [ms]."""
    from benchmarks import _served as scenario

    assert http.post("/api/estop/clear").status_code == 200
    scenario.select_robot(http, svc)
    scenario.run(http, kind="manual")
    deadman, after = svc.runner.deadman, []
    for i in range(n):
        deadman.zeroed.clear()
        r = http.post("/api/manual", json={"heading": math.pi * (i % 2), "speed": 0.5})
        if r.status_code != 200:
            raise RuntimeError(f"manual command refused: {r.text}")
        if not deadman.zeroed.wait(10.0):
            state = http.get("/api/state").json()["state"]
            raise RuntimeError(f"the deadman did not zero the coils within 10 s (run {state})")
        refreshed, zeroed = deadman.zeroes[-1]
        after.append((zeroed - refreshed) * 1e3)
    http.post("/api/runs/current/stop")
    return after


def stats(xs: list[float]) -> dict[str, float]:
    """p50 / p99 / max of ``xs`` (linear interpolation between ranks)."""
    import numpy as np

    p50, p99 = (float(v) for v in np.percentile(xs, [50, 99]))
    return {"n": len(xs), "p50": p50, "p99": p99, "max": max(xs)}


def verdicts(result: dict[str, Any], targets: dict[str, float]) -> dict[str, bool]:
    """Each target, met (True) or missed."""
    quiet, busy = result["loop_quiet_ms"], result["loop_busy_ms"]
    return {
        "estop_latch": result["estop_latch_ms"]["max"] <= targets["estop_ms"],
        "estop_answer": result["estop_answer_ms"]["max"] <= targets["estop_ms"],
        "loop_p99": busy["p99"] <= targets["loop_p99_ratio"] * quiet["p99"],
        "deadman": result["deadman_ms"]["max"] <= targets["deadman_ms"],
    }


def exit_code(result: dict[str, Any], check: bool) -> int:
    return 1 if check and not all(result["verdicts"].values()) else 0


def report(r: dict[str, Any]) -> str:
    t, v, b, s = r["targets"], r["verdicts"], r["blockers"], r["sizes"]
    quiet, busy = r["loop_quiet_ms"], r["loop_busy_ms"]
    ratio = {k: busy[k] / quiet[k] for k in ("p50", "p99", "max")}
    word = {True: "pass", False: "MISS"}
    lines = [
        f"sim rig {r['rig']['frame'][0]}×{r['rig']['frame'][1]} px, camera "
        f"{r['rig']['camera_fps']:g} fps, pipeline {r['rig']['pipeline']}",
        f"blockers: full disk, write lock held, {s['clients']} stalled /ws clients "
        f"({'all' if b['stalled_held'] else 'not all'} held to the end), ping flood "
        f"({b['sent']} frames, {b['closed']} cut, {b['refused']} refused), CSV export of "
        f"{s['export_rows']} rows ({b['exports']} done); {b['store_dropped']} store items dropped",
        f"{'figure':<40}{'p50':>9}{'p99':>9}{'max':>9}  target",
        _row(f"E-stop latched, {s['presses']} presses [ms]", r["estop_latch_ms"],
             f"max ≤ {t['estop_ms']:g} ms", word[v["estop_latch"]]),
        _row("E-stop answered [ms]", r["estop_answer_ms"], f"max ≤ {t['estop_ms']:g} ms",
             word[v["estop_answer"]]),
        _row(f"loop cycle quiet, {s['frames']} cycles [ms]", quiet),
        _row("loop cycle, every blocker [ms]", busy),
        _row("  every blocker / quiet [×]", ratio, f"p99 ≤ {t['loop_p99_ratio']:g}×",
             word[v["loop_p99"]]),
        _row(f"deadman refresh → zero, {s['refreshes']} [ms]", r["deadman_ms"],
             f"max ≤ {t['deadman_ms']:g} ms", word[v["deadman"]]),
        f"loop rate: quiet {quiet['fps']:.1f} fps, every blocker {busy['fps']:.1f} fps; "
        f"load average (1 min) {r['load_average'][0]:.1f} at the start, "
        f"{r['load_average'][1]:.1f} at the end",
    ]  # fmt: skip
    return "\n".join(lines)


def _row(name: str, x: dict[str, float], target: str = "", verdict: str = "") -> str:
    figures = "".join(f"{x[k]:>9.2f}" for k in ("p50", "p99", "max"))
    return f"{name:<40}{figures}  {target:<18}{verdict}".rstrip()
