"""``/api/field`` through TestClient on the sim test rig (issue #17): a field test held and
zeroed, its refusals, and who may start and stop it."""

from __future__ import annotations

from pathlib import Path

from pydantic import SecretStr

from backend.loop.field_test import MAX_FIELD_TEST_S
from tests.backend.fakes import START
from tests.backend.service.support import OP, auth, client_for, poll, service

ROLL = {"alpha_deg": 30, "frequency_hz": 10, "amplitude_mt": 2, "seconds": 20}


def test_a_field_test_is_held_reported_and_stopped(tmp_path: Path) -> None:
    with client_for(tmp_path) as c:
        assert c.post("/api/lease", json={}, headers=OP).status_code == 200
        assert c.get("/api/field").json() == {"active": False, "alpha_deg": None,
            "beta_deg": None, "frequency_hz": None, "amplitude_mt": None, "uniform_mt": None,
            "remaining_s": 0.0, "client": None}  # fmt: skip
        r = c.post("/api/field", json=ROLL, headers=OP)
        assert r.status_code == 200, r.text
        held = r.json()
        assert held["active"] and held["alpha_deg"] == 30 and held["beta_deg"] == 90
        assert 0 < held["remaining_s"] <= 20 and held["client"].startswith("op1")
        assert c.get("/api/state").json()["coils_active"]
        axis = {"uniform_mt": [0, 1.5, 0], "seconds": 5}  # the Y pair alone
        assert c.post("/api/field", json=axis, headers=OP).json()["uniform_mt"] == [0, 1.5, 0]
        r = c.delete("/api/field", headers={"X-Client-Id": "anyone"})  # no token configured
        assert r.status_code == 200 and not r.json()["active"]
        assert not c.get("/api/state").json()["coils_active"]
        assert service(c).rig.coils.last_command.is_off  # type: ignore[attr-defined]


def test_refusals(tmp_path: Path) -> None:
    with client_for(tmp_path) as c:
        r = c.post("/api/field", json=ROLL, headers={"X-Client-Id": "viewer"})
        assert r.status_code == 403  # no lease
        assert c.post("/api/lease", json={}, headers=OP).status_code == 200
        no_limit = {k: v for k, v in ROLL.items() if k != "seconds"}
        bad_bodies = (
            {**ROLL, "seconds": MAX_FIELD_TEST_S + 1}, {**ROLL, "amplitude_mt": -1},
            {"uniform_mt": [0, 99, 0], "seconds": 1}, {"uniform_mt": [1], "seconds": 1},
            {"seconds": 1, "volts": 3}, no_limit,
        )  # fmt: skip
        for bad in bad_bodies:
            assert c.post("/api/field", json=bad, headers=OP).status_code == 422, bad
        assert c.post("/api/estop", headers={"X-Client-Id": "anyone"}).is_success
        r = c.post("/api/field", json=ROLL, headers=OP)
        assert r.status_code == 409 and "E-stop" in r.json()["detail"]
        assert c.post("/api/estop/clear", headers=OP).is_success
        assert c.post("/api/robot", json={"x": START[0], "y": START[1]}, headers=OP).is_success
        assert c.post("/api/runs", json={"kind": "manual"}, headers=OP).status_code == 201
        r = c.post("/api/field", json=ROLL, headers=OP)
        assert r.status_code == 409 and "idle rig" in r.json()["detail"]
        assert not service(c).runner.field_test


def test_stopping_needs_the_token_when_one_is_set(tmp_path: Path) -> None:
    with client_for(tmp_path, token=SecretStr("s3cret")) as c:
        assert c.post("/api/lease", json={}, headers=auth("s3cret")).status_code == 200
        assert c.post("/api/field", json=ROLL, headers=auth("s3cret")).status_code == 200
        assert c.delete("/api/field", headers={"X-Client-Id": "viewer"}).status_code == 401
        assert c.get("/api/field").json()["active"]
        assert c.delete("/api/field", headers=auth("s3cret", "other")).status_code == 200
        poll(lambda: not c.get("/api/state").json()["coils_active"])
