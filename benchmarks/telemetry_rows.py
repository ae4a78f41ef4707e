"""``parkour bench telemetry-rows``: what filing the obstacles costs per telemetry row.

Since the replay draws each frame's safety zones, the store files the obstacle list with every
row, in a column of its own (``backend.telemetry.OVERLAY_FIELDS``) that the CSV export never
reads.  For a row of the dense scene (55 obstacles by default) this times, with and without
the obstacles:

- ``dump``: the row's JSON on the control loop's thread (``store.filed_row``) [µs];
- ``export``: the CSV export's row pass (``iter_telemetry_csv``), per chunk of 500 rows
  [µs/row], and its column pass (the time to the header) [µs/row];

as p50 / p99 / max, with the row's size [bytes] and the ratios.
"""

from __future__ import annotations

import argparse
import statistics
import time
from typing import Any

HELP = "time a telemetry row's JSON dump and CSV export, with and without its obstacles"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--rows", type=int, default=20_000, help="timed rows (≥ 1000)")
    parser.add_argument("--obstacles", type=int, default=55, help="obstacles per row")


def run(args: argparse.Namespace) -> int:
    from backend.cli.errors import UsageError

    if args.rows < 1000:
        raise UsageError("need --rows ≥ 1000")
    results = {
        label: _measure(args.rows, n) for label, n in (("bare", 0), ("obstacles", args.obstacles))
    }
    for label, r in results.items():
        print(f"{label:>9}: {r['bytes']} bytes/row; column pass {r['columns']:.1f} µs/row")
        for what in ("dump", "export"):
            xs = r[what]
            p50, p99 = _q(xs, 50), _q(xs, 99)
            print(f"  {what:>6} [µs/row] p50 {p50:7.1f}  p99 {p99:7.1f}  max {max(xs):7.1f}")
    for what in ("dump", "export"):
        ratio = _q(results["obstacles"][what], 50) / _q(results["bare"][what], 50)
        print(f"ratio {what} p50 obstacles/bare: {ratio:.2f}")
    return 0


def _q(xs: list[float], pct: int) -> float:
    return statistics.quantiles(xs, n=100, method="inclusive")[pct - 1]


def _message(n_obstacles: int) -> Any:
    from backend.messages import RunState
    from backend.telemetry import (
        CoilTelemetry,
        ObstacleTelemetry,
        RobotTelemetry,
        TelemetryMessage,
    )

    obstacles = tuple(
        ObstacleTelemetry(id=i, center=(100.0 + 31.7 * i, 200.0 + 17.3 * i), radius=21.45)
        for i in range(n_obstacles)
    )
    return TelemetryMessage(
        seq=0, t_capture=1.7e9, run_id=1, state=RunState.RUNNING, stale=False, lost_frames=0,
        fps=25.0, robot=RobotTelemetry(x=101.5, y=202.25, vx=0.5, vy=-0.25), speed_um_s=120.4,
        target=(300.0, 220.0), distance=123.45, n_obstacles=n_obstacles, obstacles=obstacles,
        command=CoilTelemetry(alpha=1.2, beta=1.5708, frequency=35.0, amplitude=1.0),
        stage_ms={f"stage{i}": 1.2345 for i in range(13)},
    )  # fmt: skip


def _measure(rows: int, n_obstacles: int) -> dict[str, Any]:
    import tempfile
    from pathlib import Path

    from backend.messages import ExitStatus
    from backend.recording.export import iter_telemetry_csv
    from backend.recording.store import RunStart, Store, filed_row

    message = _message(n_obstacles)
    dump = []
    for _ in range(rows):
        t0 = time.perf_counter_ns()
        data, overlay = filed_row(message)
        dump.append((time.perf_counter_ns() - t0) / 1e3)
    with tempfile.TemporaryDirectory() as tmp:
        store = Store(Path(tmp) / "t.db", batch_rows=500, max_queue=rows + 1)
        run_id = store.create_run(RunStart({}, {}, "bench", [], []))
        for seq in range(rows):
            store.add_telemetry(run_id, message.model_copy(update={"seq": seq}))
        store.end_run(run_id, ExitStatus.SUCCESS, "bench")
        assert store.sync(120), "the rows were not committed"
        export, last = [], time.perf_counter_ns()
        for chunk in iter_telemetry_csv(store.path, run_id, chunk_rows=500):
            now = time.perf_counter_ns()
            export.append((now - last) / 1e3 / max(1, chunk.count("\n")))
            last = now
        store.close()
    columns = export[0] / rows  # the header chunk came after the whole column pass
    return {
        "bytes": len(data) + len(overlay),
        "dump": dump,
        "export": export[1:],
        "columns": columns,
    }
