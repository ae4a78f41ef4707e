"""REST through TestClient: a full sim run, validation reasons, auth, lease, limits."""

from __future__ import annotations

import csv
import io
import re
import sqlite3
from collections.abc import Iterator
from pathlib import Path
from typing import Any, NoReturn

import pytest
from fastapi.testclient import TestClient
from pydantic import SecretStr

from backend.settings import BindRefused, Settings, check_bind
from hardware.sim.coils import SimCoils
from tests.backend.service.support import OP, arm, auth, client_for, poll, service


def test_full_run_reaches_target_and_has_telemetry_csv(tmp_path: Path) -> None:
    with client_for(tmp_path) as c:
        arm(c)
        r = c.post("/api/runs", json={"note": "first"}, headers=OP)
        assert r.status_code == 201
        run_id = r.json()["run_id"]

        def ended_and_filed() -> dict[str, Any] | bool:
            # The run's end shows at once; on a loaded machine the writer may still be filing
            # its rows (n_frames counts those queued, n_telemetry those committed): wait.
            x: dict[str, Any] = c.get(f"/api/runs/{run_id}").json()
            return x["status"] != "running" and x["n_telemetry"] == x["n_frames"] and x

        run = poll(ended_and_filed, 60)
        assert isinstance(run, dict)
        assert (run["status"], run["reason"]) == ("success", "all targets reached")
        assert run["note"] == "first"  # the note sent with the start is on the run record
        assert run["n_telemetry"] == run["n_frames"] > 5
        assert [x["id"] for x in c.get("/api/runs").json()] == [run_id]
        r = c.get(f"/api/runs/{run_id}/telemetry.csv")
        assert r.headers["content-type"].startswith("text/csv")
        assert re.fullmatch(
            rf'attachment; filename="run-{run_id:06d}_\d{{4}}-\d\d-\d\dT\d\d-\d\dZ_telemetry.csv"',
            r.headers["content-disposition"],
        )
        rows = list(csv.DictReader(io.StringIO(r.text)))
        assert len(rows) == run["n_frames"] and float(rows[-1]["distance [px]"]) <= 20.0
        kinds = [e["kind"] for e in c.get(f"/api/runs/{run_id}/events").json()]
        assert {"run_started", "target_reached", "run_complete"} <= set(kinds)
        video = poll(lambda: c.get(f"/api/runs/{run_id}/video").json()["segments"])
        assert video[0]["first_seq"] <= video[0]["last_seq"]
        assert c.get(video[0]["url"]).headers["content-type"] == "video/mp4"
        state = c.get("/api/state").json()
        assert state["state"] == "idle" and state["lease"]["holder"] == "op1@testclient"


BAD_INPUTS = [
    ("put", "/api/params", {"alpha": 0.1}, 422, "greater than or equal to 1"),
    ("put", "/api/params", {"frequency": 500}, 422, "less than or equal to 100"),
    ("put", "/api/params", {"controller": "magic"}, 422, "'none', 'rule' or 'rl'"),
    ("put", "/api/params", {"bogus": 1}, 422, "Extra inputs are not permitted"),
    ("post", "/api/robot", {"x": 5000, "y": 10}, 422, "outside the 400×300 px frame"),
    ("post", "/api/robot", {"x": 390, "y": 290}, 422, "no robot near"),
    ("post", "/api/robot", {"x": "left"}, 422, "valid number"),
    ("delete", "/api/targets/3", None, 422, "no target 3: there are 0"),
    ("put", "/api/targets/order", {"order": [1]}, 422, "permutation"),
    ("put", "/api/obstacles/99/inflation", {"delta": 5}, 404, "unknown obstacle id 99"),
    ("put", "/api/obstacles/0/inflation", {"delta": -1}, 422, "greater than or equal"),
    ("post", "/api/runs", {}, 409, "select the robot first"),
    ("post", "/api/runs/current/stop", None, 409, "no run is active"),
]


@pytest.fixture(scope="module")
def operator(tmp_path_factory: pytest.TempPathFactory) -> Iterator[TestClient]:
    """One idle server for the bad-input cases, its lease held by ``op1``, no robot chosen."""
    with client_for(tmp_path_factory.mktemp("bad")) as c:
        assert c.post("/api/lease", json={}, headers=OP).status_code == 200
        poll(lambda: c.get("/api/state").json()["seq"] > 0)
        yield c


@pytest.mark.parametrize(("method", "url", "body", "code", "reason"), BAD_INPUTS)
def test_a_bad_input_gets_its_status_and_a_plain_reason(
    operator: TestClient, method: str, url: str, body: object, code: int, reason: str
) -> None:
    seq = operator.get("/api/state").json()["seq"]
    r = operator.request(method, url, json=body, headers=OP)
    assert r.status_code == code, r.text
    assert reason in r.text
    state = poll(lambda: (s := operator.get("/api/state").json())["seq"] > seq and s)
    assert state["state"] == "idle"  # the loop kept running, nothing started


def test_malformed_json_is_a_422_and_good_edits_still_apply(operator: TestClient) -> None:
    r = operator.post("/api/robot", content=b"{not json", headers=OP | {"content-type": "json"})
    assert r.status_code == 422
    r = operator.put("/api/params", json={"alpha": 8, "controller": "none"}, headers=OP)
    assert r.json()["alpha"] == 8 and r.json()["controller"] == "none"
    assert operator.put("/api/obstacles/1/inflation", json={"delta": 7.5}, headers=OP).is_success
    assert operator.get("/api/state").json()["inflation"] == {"1": 7.5}


def test_target_and_waypoint_editing(tmp_path: Path) -> None:
    with client_for(tmp_path) as c:
        c.post("/api/lease", json={}, headers=OP)
        for x in (10, 20, 30):
            c.post("/api/targets", json={"x": x, "y": 5}, headers=OP)
        c.post("/api/targets", json={"x": 1, "y": 1, "index": 0}, headers=OP)
        assert c.get("/api/targets").json()["targets"] == [[1, 1], [10, 5], [20, 5], [30, 5]]
        c.delete("/api/targets/1", headers=OP)
        r = c.put("/api/targets/order", json={"order": [2, 0, 1]}, headers=OP)
        assert r.json()["targets"] == [[30, 5], [1, 1], [20, 5]]
        assert c.delete("/api/targets", headers=OP).json()["targets"] == []
        r = c.put("/api/waypoints", json={"points": [[5, 5], [6, 6]]}, headers=OP)
        assert r.json()["waypoints"] == [[5, 5], [6, 6]]
        assert c.get("/api/state").json()["waypoints"] == [[5, 5], [6, 6]]


def test_token_lease_and_takeover(tmp_path: Path) -> None:
    with client_for(tmp_path, token="s3cret") as c:
        assert c.get("/api/state").status_code == 200  # viewers read without a token
        assert c.post("/api/lease", json={}).status_code == 401
        r = c.post("/api/lease", json={}, headers=auth("wrong"))
        assert r.status_code == 401 and r.headers["www-authenticate"] == "Bearer"
        a, b = auth("s3cret", "alice"), auth("s3cret", "bob")
        assert c.post("/api/targets", json={"x": 1, "y": 1}, headers=a).status_code == 403
        assert c.post("/api/lease", json={}, headers=a).status_code == 200
        assert c.post("/api/targets", json={"x": 1, "y": 1}, headers=a).status_code == 200
        r = c.post("/api/targets", json={"x": 2, "y": 2}, headers=b)
        assert r.status_code == 403 and "held by alice@testclient" in r.text
        assert c.post("/api/lease", json={}, headers=b).status_code == 409
        assert c.post("/api/estop", headers=b).status_code == 200  # E-stop needs no lease
        assert c.post("/api/estop/clear", headers=b).status_code == 403
        assert c.post("/api/estop/clear", headers={"X-Client-Id": "viewer"}).status_code == 401
        assert c.post("/api/lease", json={"takeover": True}, headers=b).status_code == 200
        assert c.post("/api/estop/clear", headers=b).status_code == 200
        assert c.post("/api/targets", json={"x": 3, "y": 3}, headers=a).status_code == 403
        store = service(c).store
        takeover = [e for e in store.events() if e.kind == "lease_takeover"]
        assert takeover[0].message == "bob@testclient took control from alice@testclient"
        control = [e for e in store.events() if e.kind == "control"]
        assert {e.client for e in control} == {"alice@testclient", "bob@testclient"}
        assert any((e.data or {}).get("action") == "estop" for e in control)
        log = c.get("/api/events", params={"limit": 3}).json()
        assert len(log) == 3 and log[0]["id"] < log[-1]["id"]
        assert c.get("/api/events", params={"limit": 0}).status_code == 422


def test_estop_zeroes_coils_through_rest(tmp_path: Path) -> None:
    with client_for(tmp_path) as c:
        arm(c)
        c.put("/api/targets", json={"points": [[390, 290]]}, headers=OP)
        run_id = c.post("/api/runs", json={}, headers=OP).json()["run_id"]
        coils = service(c).rig.coils
        assert isinstance(coils, SimCoils)
        poll(lambda: coils.apply_count > 2)
        assert c.post("/api/estop", headers=OP).json() == {"estop": True}
        assert coils.last_command.is_off
        run = poll(lambda: (x := c.get(f"/api/runs/{run_id}").json())["status"] != "running" and x)
        assert (run["status"], run["reason"]) == ("abort", "E-stop")
        r = c.post("/api/runs", json={}, headers=OP)
        assert r.status_code == 409 and "E-stop is latched" in r.text


def test_limits_cors_and_static(tmp_path: Path) -> None:
    (tmp_path / "frontend").mkdir()
    (tmp_path / "frontend" / "index.html").write_text("<h1>dash</h1>")
    with client_for(tmp_path, max_request_bytes=2048) as c:
        c.post("/api/lease", json={}, headers=OP)
        big = {"points": [[1.0, 1.0]] * 250}
        r = c.put("/api/targets", json=big, headers=OP)
        assert r.status_code == 413 and "larger than 2048" in r.text
        r = c.get("/api/state", headers={"Origin": "http://evil.example"})
        assert "access-control-allow-origin" not in r.headers
        r = c.post("/api/estop", headers=OP | {"Origin": "http://evil.example"})
        assert r.status_code == 403 and "cross-origin" in r.text
        assert not service(c).runner.status.estop
        same = c.post("/api/estop", headers=OP | {"Origin": "http://testserver"})
        assert same.status_code == 200
        assert c.get("/").text == "<h1>dash</h1>"
        assert c.get("/docs").status_code == 200
        bad = c.get("/api/state", headers={"X-Client-Id": "a b"})
        assert bad.status_code == 422


def test_bind_refused_beyond_loopback_without_token() -> None:
    check_bind(Settings(host="127.0.0.1"))
    check_bind(Settings(host="::1"))
    try:
        check_bind(Settings(host="0.0.0.0"))
    except BindRefused as exc:
        assert "PARKOUR_TOKEN" in str(exc)
    else:
        raise AssertionError("0.0.0.0 without a token must be refused")
    check_bind(Settings(host="0.0.0.0", token=SecretStr("t")))


def test_a_viewer_without_a_token_can_estop_but_not_clear(tmp_path: Path) -> None:
    with client_for(tmp_path, token="s3cret") as c:
        viewer = {"X-Client-Id": "viewer"}
        assert c.post("/api/estop", headers=viewer).json() == {"estop": True}
        assert service(c).runner.status.estop
        assert c.post("/api/estop/clear", headers=viewer).status_code == 401
        pressed = [e for e in service(c).store.events() if e.kind == "estop"]
        assert pressed[0].message == "E-stop pressed by viewer@testclient"


def test_rest_estop_latches_even_when_the_event_store_fails(tmp_path: Path) -> None:
    with client_for(tmp_path) as c:

        def locked(*args: object, **kwargs: object) -> NoReturn:
            raise sqlite3.OperationalError("database is locked")

        service(c).store.add_event = locked  # type: ignore[method-assign]
        assert c.post("/api/estop", headers=OP).json() == {"estop": True}
        assert service(c).runner.status.estop
        coils = service(c).rig.coils
        assert isinstance(coils, SimCoils) and coils.last_command.is_off


def test_typed_answers_keep_the_fields_the_dashboard_reads(tmp_path: Path) -> None:
    """The response models type the JSON; they rename, drop and coerce nothing (``pinned``
    stays 0/1, points stay [x, y] lists)."""
    with client_for(tmp_path) as c:
        state = c.get("/api/state", headers=OP).json()
        free = {"holder": None, "since": None, "previous": None, "reason": None}
        assert state["lease"] == free
        assert state["you"] == "op1@testclient" and state["rig"] == service(c).rig.info
        assert {"state", "params", "frame_size", "um_per_px", "inflation"} <= set(state)
        lease = c.post("/api/lease", json={}, headers=OP).json()
        assert set(lease) == {*free, "ttl_s", "expires_in_s"}
        assert set(c.get("/api/params").json()) == {*state["params"], "lost_robot_frames"}
        arm(c)
        r = c.put("/api/waypoints", json={"points": [[100, 50]]}, headers=OP)
        assert r.json() == {"waypoints": [[100.0, 50.0]]}
        run_id = c.post("/api/runs", json={}, headers=OP).json()["run_id"]
        run = c.get(f"/api/runs/{run_id}").json()
        assert run["pinned"] == 0 and run["pinned"] is not False and run["status"] == "running"
        assert run["waypoints"] == [[100.0, 50.0]] and "n_telemetry" in run
        assert c.get("/api/runs").json()[0]["id"] == run_id
        stopped = c.post("/api/runs/current/stop", headers=OP).json()
        assert stopped == {"run_id": run_id, "stopped": True}
