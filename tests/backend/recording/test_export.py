"""The telemetry CSV's format: a unit in every header that has one, ISO 8601 UTC times beside
the numeric seconds, no column that a null nested value would leave empty twice over, and no
per-frame lists (the obstacles stay in the store, for the replay)."""

from __future__ import annotations

import csv
import io
import re
from datetime import UTC, datetime
from pathlib import Path

from backend.recording.export import header, iso_utc
from backend.recording.store import RunStart, Store
from tests.backend.fakes import telemetry_row

START = RunStart({"alpha": 6.0}, {"rig": "sim"}, "0.1.0", [(1.0, 2.0)], [], "op@host")
UNITLESS = {"seq", "v", "robot_state", "mode", "case", "target_index", "plan_status", "vetoed",
            "command", "n_obstacles", "run_id", "state", "stale", "lost_frames"}  # fmt: skip
ON = {"alpha": 1.5, "beta": 1.5708, "frequency": 35.0, "amplitude": 2.0}


def _csv(store: Store, run_id: int) -> tuple[list[str], list[dict[str, str]]]:
    text = store.telemetry_csv(run_id)
    columns = next(csv.reader(io.StringIO(text)))
    return columns, list(csv.DictReader(io.StringIO(text)))


def test_headers_carry_units_and_times_come_in_iso_8601_utc(tmp_path: Path) -> None:
    store = Store(tmp_path / "s.db")
    run_id = store.create_run(START)
    t0 = store.get_run(run_id)["started_at"]  # type: ignore[index]
    robot = {"x": 10.0, "y": 20.0, "vx": 0.5, "vy": 0.0}
    store.add_telemetry(run_id, telemetry_row(1, t0 + 0.25, run_id))  # unselected, coils off
    store.add_telemetry(
        run_id,
        telemetry_row(2, t0 + 1.5, run_id, robot=robot, target=(50, 60), distance=50.0,
                      steer_point=(30, 40), speed_um_s=12.5, speed_px_frame=0.5, command=ON,
                      obstacles=[{"id": 3, "center": (5.0, 5.0), "radius": 4.0}],
                      stage_ms={"plan": 1.25}),
    )  # fmt: skip
    columns, rows = _csv(store, run_id)
    assert columns[:4] == ["seq", "t [s]", "t_capture [epoch s]", "time_utc [ISO 8601]"]
    assert len(columns) == len(set(columns))
    for name in columns:  # every header is "name [unit]", or a label, flag or count
        assert re.fullmatch(r"[\w.]+ \[[^\]]+\]", name) or name in UNITLESS, name
    wanted = ("distance [px]", "speed [µm/s]", "speed_px [px/frame]", "robot.x [px]",
              "target.x [px]", "steer_point.y [px]", "command.frequency [Hz]",
              "command.amplitude [mT]", "command.alpha [rad]", "fps [Hz]",
              "stage.plan [ms]")  # fmt: skip
    for name in wanted:
        assert name in columns, (name, columns)
    # a null nested value has no column of its own; nothing of the obstacle list is written
    assert not {"robot", "target", "steer_point"} & set(columns)
    assert not [c for c in columns if c.startswith("obstacles")]
    assert [r["command"] for r in rows] == ["off", "on"]
    assert columns.index("command") + 1 == columns.index("command.alpha [rad]")  # in order
    assert [r["t [s]"] for r in rows] == ["0.25", "1.5"]
    for r in rows:
        t = float(r["t_capture [epoch s]"])
        stamp = r["time_utc [ISO 8601]"]
        assert re.fullmatch(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\.\d{3}Z", stamp), stamp
        assert abs(datetime.fromisoformat(stamp).timestamp() - t) < 1e-3
    assert (rows[0]["robot.x [px]"], rows[1]["robot.x [px]"]) == ("", "10.0")
    store.close()


def test_header_and_iso_helpers() -> None:
    assert header("distance") == "distance [px]"
    assert header("speed_um_s") == "speed [µm/s]"
    assert header("stage_ms.segment") == "stage.segment [ms]"
    assert header("mode") == "mode"
    assert header("some_future_field") == "some_future_field"  # unknown: its own name
    assert iso_utc(0.0) == "1970-01-01T00:00:00.000Z"
    assert iso_utc(1.7e9 + 0.1234) == "2023-11-14T22:13:20.123Z"
    assert datetime.fromisoformat(iso_utc(1.7e9)) == datetime.fromtimestamp(1.7e9, UTC)


def test_a_nested_field_never_set_has_no_column(tmp_path: Path) -> None:
    store = Store(tmp_path / "s.db")
    run_id = store.create_run(START)
    for seq in range(3):  # never selected, never a target, coils off
        store.add_telemetry(run_id, telemetry_row(seq, 1.0 + seq, run_id))
    columns, rows = _csv(store, run_id)
    assert not {"robot", "target", "steer_point"} & set(columns), columns
    assert [r["command"] for r in rows] == ["off"] * 3  # a scalar it holds keeps its column
    store.close()
