"""The operator's state survives a restart (targets, waypoints, inflation, robot selection,
loop parameters; never the lease, never a run); a bad file is put aside and the service
starts empty; a failed save is reported and the state in memory stays right."""

from __future__ import annotations

import errno
import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient
from hypothesis import given, settings
from hypothesis import strategies as st

from backend.loop.contract import Controller
from backend.loop.status import RunnerStatus
from backend.service.operator_state import (
    OperatorState,
    SavedInflation,
    StateSaver,
    dump_state,
    load_state,
    snapshot,
    write_atomic,
)
from backend.service.restore import NotRestored, match_obstacle
from backend.service.schemas import CameraIn, ParamsIn, PointIn
from backend.telemetry import ObstacleTelemetry
from tests.backend.fakes import GOAL, START, StraightLinePipeline
from tests.backend.service.support import OP, arm, client_for, poll, service

STATE_FILE = "operator_state.json"


def saved_targets(path: Path) -> list[PointIn]:
    state = load_state(path).state
    assert state is not None, f"no valid state in {path}"
    return state.targets


def events_of(c: TestClient, kind: str) -> list[dict[str, Any]]:
    events = c.get("/api/events", params={"limit": 10_000}).json()
    return [e for e in events if e["kind"] == kind]


def restored(c: TestClient) -> dict[str, Any]:
    [event] = poll(lambda: events_of(c, "operator_state_restored"))
    return event


def set_everything(c: TestClient) -> None:
    """Lease, robot at START, a target at GOAL, a waypoint, δ on obstacle 1, parameters."""
    arm(c)
    assert c.post("/api/waypoints", json={"x": 200, "y": 150}, headers=OP).status_code == 200
    r = c.put("/api/obstacles/1/inflation", json={"delta": 7.5}, headers=OP)
    assert r.status_code == 200, r.text
    params = {"alpha": 9.0, "frequency": 20.0, "controller": "none", "lost_robot_frames": 40}
    assert c.put("/api/params", json=params, headers=OP).status_code == 200


def test_the_operator_state_survives_a_restart_and_the_lease_does_not(tmp_path: Path) -> None:
    with client_for(tmp_path) as c:
        set_everything(c)
        before = c.get("/api/params").json()
        assert c.get("/api/lease").json()["holder"] == "op1@testclient"
    saved = json.loads((tmp_path / STATE_FILE).read_text())
    assert saved["targets"] == [{"x": GOAL[0], "y": GOAL[1]}] and "lease" not in saved
    with client_for(tmp_path) as c:
        event = restored(c)
        assert event["message"] == (
            "restored 1 target, 1 waypoint, 1 inflation, robot at (60, 60), the loop parameters"
        )
        assert event["severity"] == "info" and event["data"]["refused"] == []
        state = c.get("/api/state").json()
        assert state["targets"] == [list(GOAL)] and state["waypoints"] == [[200.0, 150.0]]
        assert state["inflation"] == {"1": 7.5}
        assert state["robot"] == pytest.approx(START, abs=1.0)
        assert c.get("/api/params").json() == before
        assert state["lease"]["holder"] is None  # a restarted service hands control to no one
        assert c.post("/api/targets", json={"x": 5, "y": 5}, headers=OP).status_code == 403
        pipeline = service(c).runner.pipeline
        assert isinstance(pipeline, StraightLinePipeline)
        assert pipeline.selected and pipeline.inflation == {1: 7.5}
        assert pipeline.params.alpha == 9.0 and pipeline.targets == [GOAL]


def test_a_latched_estop_stays_latched_after_a_restart(tmp_path: Path) -> None:
    with client_for(tmp_path) as c:
        arm(c)
        assert c.post("/api/estop", headers={"X-Client-Id": "anyone"}).is_success
    assert json.loads((tmp_path / STATE_FILE).read_text())["estop"] is True
    with client_for(tmp_path) as c:
        state = c.get("/api/state").json()
        assert state["estop"] and not state["coils_active"]
        event = events_of(c, "estop")[-1]  # the first service's own is on file too
        assert "the restart (latched at shutdown)" in event["message"]
        r = c.post("/api/runs", json={}, headers=OP)
        assert r.status_code in (403, 409)  # no lease yet, or the latch: nothing starts
        assert c.post("/api/lease", json={}, headers=OP).status_code == 200
        assert c.post("/api/runs", json={}, headers=OP).status_code == 409
        assert c.post("/api/estop/clear", headers=OP).is_success
    with client_for(tmp_path) as c:  # cleared, and the file says so
        assert not c.get("/api/state").json()["estop"]


def test_the_camera_settings_survive_a_restart_as_far_as_the_camera_has_them(
    tmp_path: Path,
) -> None:
    with client_for(tmp_path) as c:
        assert c.post("/api/lease", json={}, headers=OP).status_code == 200
        change = {"exposure_ms": 0.8, "gain_db": 3.0}
        assert c.put("/api/camera", json=change, headers=OP).status_code == 200
    saved = json.loads((tmp_path / STATE_FILE).read_text())["camera"]
    assert saved == {**change, "fps": None, "auto_exposure": None}
    with client_for(tmp_path) as c:
        assert c.get("/api/camera").json()["settings"]["exposure_ms"] == 0.8
        assert c.get("/api/camera").json()["settings"]["gain_db"] == 3.0
    # a state file from another camera: what this one lacks is refused, and said
    state = json.loads((tmp_path / STATE_FILE).read_text())
    state["camera"] = {"exposure_ms": 1.0, "fps": 60.0}
    (tmp_path / STATE_FILE).write_text(json.dumps(state))
    with client_for(tmp_path) as c:
        refused = poll(lambda: events_of(c, "operator_state_refused"))
        assert "camera settings not restored" in refused[-1]["message"]
        assert "fps (this camera has none)" in refused[-1]["message"]
        assert c.get("/api/camera").json()["settings"]["exposure_ms"] == 1.0  # what it has


def test_what_is_saved_while_running_restores_as_after_a_crash(tmp_path: Path) -> None:
    """No shutdown save: a second service starts from a copy of the file the first one keeps
    writing while it runs (as a killed process would leave it)."""
    crashed = tmp_path / "crashed"
    crashed.mkdir()
    with client_for(tmp_path / "live") as c:
        set_everything(c)
        file = tmp_path / "live" / STATE_FILE
        poll(lambda: file.is_file() and saved_targets(file) == [PointIn(x=GOAL[0], y=GOAL[1])])
        poll(lambda: (load_state(file).state or OperatorState()).params.alpha == 9.0)
        (crashed / STATE_FILE).write_bytes(file.read_bytes())
    with client_for(crashed) as c:
        assert "restored 1 target, 1 waypoint, 1 inflation" in restored(c)["message"]
        assert c.get("/api/params").json()["alpha"] == 9.0


def test_a_run_active_at_shutdown_ends_and_is_not_resumed(tmp_path: Path) -> None:
    with client_for(tmp_path) as c:
        arm(c)
        run_id = c.post("/api/runs", json={}, headers=OP).json()["run_id"]
        poll(lambda: c.get("/api/state").json()["seq"] > 3)
    with client_for(tmp_path) as c:
        restored(c)
        state = c.get("/api/state").json()
        assert state["state"] == "idle" and state["run_id"] is None
        run = c.get(f"/api/runs/{run_id}").json()
        assert (run["status"], run["reason"]) == ("abort", "shutdown")
        assert state["targets"] == [list(GOAL)]


def test_a_robot_not_found_at_its_last_position_is_reported(tmp_path: Path) -> None:
    far = OperatorState(robot=PointIn(x=300, y=250))  # the test world's robot is at START
    (tmp_path / STATE_FILE).write_bytes(dump_state(far))
    with client_for(tmp_path) as c:
        event = restored(c)
        assert event["severity"] == "warning" and "no robot" in event["message"]
        assert "robot: no robot near (300, 250)" in event["message"]  # the selection's reason
        assert c.get("/api/state").json()["robot"] is None


def test_points_outside_the_frame_are_dropped_and_named(tmp_path: Path) -> None:
    state = OperatorState(targets=[PointIn(x=100, y=100), PointIn(x=5000, y=100)])
    (tmp_path / STATE_FILE).write_bytes(dump_state(state))
    with client_for(tmp_path) as c:
        event = restored(c)
        assert "restored 1 target" in event["message"]
        assert "target 1 (5000, 100): outside the 400×300 px frame" in event["message"]
        assert c.get("/api/state").json()["targets"] == [[100.0, 100.0]]


def valid_file() -> dict[str, Any]:
    return json.loads(dump_state(OperatorState(targets=[PointIn(x=10, y=20)])))


def edited(**changes: Any) -> bytes:
    return json.dumps(valid_file() | changes).encode()


BAD_FILES = {
    "truncated": dump_state(OperatorState(targets=[PointIn(x=10, y=20)]))[:25],
    "not json": b"\xff\xfe targets!",
    "a list": b"[1, 2]",
    "unknown field": edited(lease={"holder": "op1"}),
    "NaN": edited(targets=[{"x": "NaN", "y": 1}]).replace(b'"NaN"', b"NaN"),
    "Infinity (1e309)": edited(robot={"x": 1, "y": 1}).replace(b'"x": 1,', b'"x": 1e309,'),
    "negative coordinate": edited(waypoints=[{"x": -1, "y": 1}]),
    "delta over 1000 px": edited(inflation=[{"obstacle": 1, "delta": 5000}]),
    "alpha below 1": edited(params={"alpha": 0.5}),
    "obstacle id over int64": edited(inflation=[{"obstacle": 2**63, "delta": 1}]),
    "a later version": edited(v=2),
}


@pytest.mark.parametrize("content", BAD_FILES.values(), ids=BAD_FILES.keys())
def test_a_bad_file_is_put_aside_and_the_service_starts_empty(
    tmp_path: Path, content: bytes
) -> None:
    (tmp_path / STATE_FILE).write_bytes(content)
    with client_for(tmp_path) as c:
        [event] = poll(lambda: events_of(c, "operator_state_refused"))
        assert event["severity"] == "warning" and "starting empty" in event["message"]
        assert f"{STATE_FILE} is invalid" in event["message"]
        [aside] = tmp_path.glob(f"{STATE_FILE}.*.corrupt")
        assert aside.read_bytes() == content and aside.name in event["message"]
        state = c.get("/api/state").json()
        assert state["targets"] == [] and state["robot"] is None
        assert c.get("/api/params").json()["alpha"] == 6.0  # the defaults
        assert not events_of(c, "operator_state_restored")
        arm(c)  # and it works: the new state is saved over nothing
    assert saved_targets(tmp_path / STATE_FILE) == [PointIn(x=GOAL[0], y=GOAL[1])]


def test_an_unwritable_state_file_is_reported_and_nothing_else_fails(tmp_path: Path) -> None:
    (tmp_path / f"{STATE_FILE}.tmp").mkdir()  # the temp file cannot be created (even as root)
    with client_for(tmp_path) as c:
        arm(c)  # every request succeeds
        [event] = poll(lambda: events_of(c, "operator_state_unsaved"))
        assert event["severity"] == "warning" and "kept in memory" in event["message"]
        state = c.get("/api/state").json()
        assert state["operator_state_saved"] is False and state["targets"] == [list(GOAL)]
        assert STATE_FILE in state["operator_state_error"]
        assert c.post("/api/estop", headers=OP).status_code == 200
        assert c.post("/api/estop/clear", headers=OP).status_code == 200
        assert len(events_of(c, "operator_state_unsaved")) == 1  # once per change, not per try
        (tmp_path / f"{STATE_FILE}.tmp").rmdir()
        poll(lambda: events_of(c, "operator_state_saved"))
        assert c.get("/api/state").json()["operator_state_saved"] is True
        assert saved_targets(tmp_path / STATE_FILE) == [PointIn(x=GOAL[0], y=GOAL[1])]


def test_a_full_disk_keeps_the_last_good_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / STATE_FILE
    status = [RunnerStatus(targets=((1.0, 2.0),))]
    health: list[tuple[bool, str | None]] = []
    saver = StateSaver(path, lambda: status[0], dict, lambda ok, why: health.append((ok, why)))
    assert saver.save() and saved_targets(path) == [PointIn(x=1, y=2)]

    def full(src: Any, dst: Any) -> None:
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "replace", full)
    status[0] = RunnerStatus(targets=((3.0, 4.0),))
    assert not saver.save() and not saver.save()
    assert saver.ok is False and "No space left" in (saver.error or "")
    assert [ok for ok, _ in health] == [False]
    assert saved_targets(path) == [PointIn(x=1, y=2)]
    assert not list(tmp_path.glob("*.tmp"))  # no half-written temp file is left behind
    monkeypatch.undo()
    assert saver.save() and saver.ok and [ok for ok, _ in health] == [False, True]
    assert saved_targets(path) == [PointIn(x=3, y=4)]


def test_the_saver_writes_changes_only_and_robot_moves_sparingly(tmp_path: Path) -> None:
    path = tmp_path / STATE_FILE
    status = [RunnerStatus(robot=(10.0, 10.0))]
    saver = StateSaver(path, lambda: status[0], dict, lambda ok, why: None, robot_every_s=3600)
    assert saver.save()
    first = path.stat().st_mtime_ns, saver.saved
    assert saver.save() and saver.saved is first[1]  # nothing changed: no write
    status[0] = RunnerStatus(robot=(11.0, 10.0))
    assert saver.save() and saver.saved is first[1]  # a robot move waits for robot_every_s
    assert saver.save(force=True) and saver.saved is not first[1]  # ... or the final save
    status[0] = RunnerStatus(robot=(12.0, 10.0), targets=((5.0, 5.0),))
    assert saver.save() and saver.saved is not None and saver.saved.robot == PointIn(x=12, y=10)


def test_the_saver_keeps_last_positions_on_the_image(tmp_path: Path) -> None:
    status = [RunnerStatus(robot=(10.0, 10.0), inflation=((1, 2.0),))]
    frame = [{1: (50.0, 60.0), 2: (70.0, 80.0)}]
    saver = StateSaver(
        tmp_path / STATE_FILE, lambda: status[0], lambda: frame[0], lambda ok, why: None
    )
    assert saver.save() and saver.saved is not None
    assert saver.saved.inflation[0].at == PointIn(x=50, y=60)
    status[0] = RunnerStatus(robot=(-3.0, 10.0), inflation=((1, 2.0),), targets=((1.0, 1.0),))
    frame[0] = {2: (-5.0, 80.0)}  # obstacle 1 out of view; 2 half out of the image
    assert saver.save() and saver.saved.targets == [PointIn(x=1, y=1)]
    assert saver.saved.robot == PointIn(x=10, y=10)  # the filter coasted off the image
    assert saver.saved.inflation[0].at == PointIn(x=50, y=60)  # where it was last seen


def test_an_inflation_follows_its_obstacle_to_its_new_id() -> None:
    seen = (
        ObstacleTelemetry(id=0, center=(100.0, 100.0), radius=20.0),
        ObstacleTelemetry(id=5, center=(300.0, 100.0), radius=20.0),
    )
    entry = SavedInflation(obstacle=2, delta=4.0, at=PointIn(x=305, y=110))
    assert match_obstacle(entry, seen) == 5
    assert match_obstacle(SavedInflation(obstacle=2, delta=4.0), seen) == 2  # no centre saved
    assert match_obstacle(entry, ()) == 2  # the pipeline lists no obstacles
    with pytest.raises(NotRestored, match=r"no obstacle at \(200, 100\)"):
        match_obstacle(SavedInflation(obstacle=2, delta=4.0, at=PointIn(x=200, y=100)), seen)


def test_a_snapshot_keeps_obstacle_centres_and_drops_removed_inflations() -> None:
    status = RunnerStatus(inflation=((1, 3.0), (2, 0.0), (4, 1.5)), robot=(-2.0, 5.0))
    state = snapshot(status, {1: (50.0, 60.0)})
    assert [(i.obstacle, i.delta, i.at) for i in state.inflation] == [
        (1, 3.0, PointIn(x=50, y=60)),
        (4, 1.5, None),
    ]
    assert state.robot is None  # a position off the image is no position to select at


coord = st.floats(min_value=0.0, max_value=100_000.0, allow_nan=False)
points = st.lists(st.builds(PointIn, x=coord, y=coord), max_size=8)
params = st.fixed_dictionaries(
    {},
    optional={
        "alpha": st.floats(1.0, 50.0),
        "robot_radius": st.floats(0.001, 500.0),
        "arrival_radius": st.floats(0.001, 1000.0),
        "frequency": st.floats(0.001, 100.0),
        "amplitude": st.floats(0.001, 20.0),
        "controller": st.sampled_from(list(Controller)),
        "use_global": st.booleans(),
        "loop_targets": st.booleans(),
        "lost_robot_frames": st.integers(1, 10_000),
    },
)
inflations = st.lists(
    st.builds(
        SavedInflation,
        obstacle=st.integers(0, 2**63 - 1),
        delta=st.floats(0.0, 1000.0),
        at=st.none() | st.builds(PointIn, x=coord, y=coord),
    ),
    max_size=5,
)
states = st.builds(
    OperatorState,
    saved_at=st.floats(0.0, 4e9),
    targets=points,
    waypoints=points,
    inflation=inflations,
    robot=st.none() | st.builds(PointIn, x=coord, y=coord),
    params=params.map(lambda p: ParamsIn.model_validate(p)),
    estop=st.booleans(),
    camera=st.none()
    | st.builds(
        CameraIn,
        exposure_ms=st.none() | st.floats(0.01, 10_000.0),
        gain_db=st.none() | st.floats(-100.0, 100.0),
        fps=st.none() | st.floats(0.5, 10_000.0),
        auto_exposure=st.none() | st.booleans(),
    ),
)


@settings(max_examples=200, deadline=None)
@given(states)
def test_any_valid_state_round_trips_through_the_file(state: OperatorState) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / STATE_FILE
        write_atomic(path, dump_state(state))
        loaded = load_state(path)
    assert loaded.problem is None and loaded.state == state
    back = loaded.state
    assert all(math.isfinite(p.x) for p in back.targets + back.waypoints)
