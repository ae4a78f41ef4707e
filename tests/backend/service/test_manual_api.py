"""``POST /api/manual`` through TestClient on the sim test rig: a manual run driven by hand and
recorded, the deadman, the lease, the E-stop and input validation."""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

from fastapi.testclient import TestClient
from pydantic import SecretStr

from backend.loop.safety import DEADMAN_S, MANUAL_TTL_S
from tests.backend.fakes import START
from tests.backend.service.support import OP, auth, client_for, poll, service

RIGHT = {"heading": 0.0, "speed": 1.0}
LATE_S = 1.0  # zeroed later than this: the watchdog is stuck, not only the machine busy


def manual_run(c: TestClient) -> int:
    assert c.post("/api/lease", json={}, headers=OP).status_code == 200
    assert c.post("/api/robot", json={"x": START[0], "y": START[1]}, headers=OP).is_success
    r = c.post("/api/runs", json={"kind": "manual", "note": "by hand"}, headers=OP)
    assert r.status_code == 201, r.text
    return int(r.json()["run_id"])


def next_frame(c: TestClient) -> None:
    seq = service(c).runner.status.seq
    poll(lambda: service(c).runner.status.seq > seq, 10)


def test_a_manual_run_is_driven_by_hand_and_recorded(tmp_path: Path) -> None:
    with client_for(tmp_path) as c:
        run_id = manual_run(c)
        service(c).runner.deadman.ttl_s = 60.0  # the deadman is the next test's; not timing
        x0 = c.get("/api/state").json()["robot"][0]
        for _ in range(15):
            r = c.post("/api/manual", json={"heading": 0.0, "speed": 0.5}, headers=OP)
            assert r.status_code == 200, r.text
            body = r.json()
            assert body["run_id"] == run_id and body["driving"] and body["speed"] == 0.5
            assert 0.0 < body["expires_in_s"] <= body["ttl_s"] and body["deadman_s"] == DEADMAN_S
            next_frame(c)
        state = c.get("/api/state").json()
        assert state["coils_active"] and state["robot"][0] > x0 + 20.0  # it went right
        r = c.post("/api/manual", json={"heading": 0.0, "speed": 0.0}, headers=OP)
        assert r.status_code == 200 and not r.json()["driving"]
        assert not c.get("/api/state").json()["coils_active"]  # zero at once on letting go
        assert c.post("/api/runs/current/stop", headers=OP).is_success
        run = poll(lambda: (x := c.get(f"/api/runs/{run_id}").json())["status"] != "running" and x)
        assert (run["status"], run["note"], run["kind"]) == ("abort", "by hand", "manual")
        assert service(c).store.run_kind(run_id) == "manual"
        assert [r["kind"] for r in c.get("/api/runs").json()] == ["manual"]
        rows = list(csv.DictReader(io.StringIO(c.get(f"/api/runs/{run_id}/telemetry.csv").text)))
        driven = [row for row in rows if row["command"] == "on"]
        x = [float(row["robot.x [px]"]) for row in driven]
        assert len(driven) >= 10 and x[0] < x[-1]
        p = c.get("/api/params").json()
        assert {float(row["command.frequency [Hz]"]) for row in driven} == {0.5 * p["frequency"]}
        alphas = [float(row["command.alpha [rad]"]) for row in driven]
        assert all(math.isclose(a, math.pi / 2, abs_tol=1e-4) for a in alphas)
        kinds = [e["data"] for e in c.get(f"/api/runs/{run_id}/events").json()]
        assert {"run_kind": "manual"} in kinds
        assert c.get("/api/manual").json()["run_id"] is None


def test_the_deadman_zeroes_the_served_coils_when_not_refreshed(tmp_path: Path) -> None:
    with client_for(tmp_path) as c:
        manual_run(c)
        deadman = service(c).runner.deadman
        assert c.post("/api/manual", json=RIGHT, headers=OP).status_code == 200
        assert deadman.zeroed.wait(5.0)
        refreshed, zeroed = deadman.zeroes[-1]
        assert MANUAL_TTL_S <= zeroed - refreshed <= LATE_S  # bench safety: ≤ DEADMAN_S
        assert not c.get("/api/state").json()["coils_active"]
        assert not c.get("/api/manual").json()["driving"]
        assert c.get("/api/state").json()["state"] == "running"


def test_manual_drive_needs_the_lease(tmp_path: Path) -> None:
    with client_for(tmp_path) as c:
        manual_run(c)
        other = {"X-Client-Id": "viewer"}
        r = c.post("/api/manual", json=RIGHT, headers=other)
        assert r.status_code == 403 and "lease" in r.json()["detail"]
        assert c.get("/api/manual").json()["driving"] is False


def test_manual_drive_needs_the_token_when_one_is_set(tmp_path: Path) -> None:
    with client_for(tmp_path, token=SecretStr("s3cret")) as c:
        r = c.post("/api/manual", json=RIGHT, headers=OP)
        assert r.status_code == 401
        assert c.post("/api/lease", json={}, headers=auth("s3cret")).status_code == 200
        r = c.post("/api/manual", json=RIGHT, headers=auth("s3cret"))
        assert r.status_code == 409 and "no manual run" in r.json()["detail"]


def test_no_manual_run_or_a_latched_estop_is_a_409(tmp_path: Path) -> None:
    with client_for(tmp_path) as c:
        assert c.post("/api/lease", json={}, headers=OP).status_code == 200
        r = c.post("/api/manual", json=RIGHT, headers=OP)
        assert r.status_code == 409 and "no manual run" in r.json()["detail"]
        manual_run(c)
        assert c.post("/api/estop", headers={"X-Client-Id": "anyone"}).is_success
        r = c.post("/api/manual", json=RIGHT, headers=OP)
        assert r.status_code == 409 and "E-stop" in r.json()["detail"]
        assert not c.get("/api/state").json()["coils_active"]


def test_a_stop_is_accepted_whatever_the_state(tmp_path: Path) -> None:
    """A page that lets go just as the run ends (or the E-stop latches) gets no error."""
    stop = {"heading": 0.0, "speed": 0.0}
    with client_for(tmp_path) as c:
        assert c.post("/api/lease", json={}, headers=OP).status_code == 200
        assert c.post("/api/manual", json=stop, headers=OP).status_code == 200  # no run
        manual_run(c)
        assert c.post("/api/manual", json=RIGHT, headers=OP).status_code == 200
        assert c.post("/api/estop", headers={"X-Client-Id": "anyone"}).is_success
        r = c.post("/api/manual", json=stop, headers=OP)
        assert r.status_code == 200 and r.json()["driving"] is False
        assert c.post("/api/manual", json=RIGHT, headers=OP).status_code == 409
        assert not c.get("/api/state").json()["coils_active"]


def test_bad_manual_commands_are_a_422(tmp_path: Path) -> None:
    with client_for(tmp_path) as c:
        manual_run(c)
        cases: list[tuple[bytes, str]] = [
            (b'{"heading": NaN, "speed": 1}', "finite number"),
            (b'{"heading": 0, "speed": Infinity}', "finite number"),
            (b'{"heading": 1e309, "speed": 1}', "finite number"),
            (b'{"heading": 0, "speed": 1.5}', "less than or equal to 1"),
            (b'{"heading": 0, "speed": -0.1}', "greater than or equal to 0"),
            (b'{"heading": "north", "speed": 1}', "valid number"),
            (b'{"speed": 1}', "Field required"),
            (b'{"heading": 0, "speed": 1, "turbo": true}', "Extra inputs"),
        ]
        for body, reason in cases:
            headers = OP | {"content-type": "application/json"}
            r = c.post("/api/manual", content=body, headers=headers)
            assert r.status_code == 422, (body, r.text)
            assert reason in r.text, (body, r.text)
        r = c.post("/api/runs", json={"kind": "joystick"}, headers=OP)
        assert r.status_code == 422 and "'auto' or 'manual'" in r.text
        assert not c.get("/api/manual").json()["driving"]


def test_commands_are_assisted_unless_the_operator_turns_it_off(tmp_path: Path) -> None:
    with client_for(tmp_path) as c:
        manual_run(c)
        service(c).runner.deadman.ttl_s = 60.0
        r = c.post("/api/manual", json=RIGHT, headers=OP)
        assert r.status_code == 200 and r.json()["assist"] is True  # the default
        r = c.post("/api/manual", json={**RIGHT, "assist": False}, headers=OP)
        assert r.status_code == 200 and r.json()["assist"] is False
        r = c.post("/api/manual", json={**RIGHT, "assist": "sometimes"}, headers=OP)
        assert r.status_code == 422
