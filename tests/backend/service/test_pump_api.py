"""``/api/pump`` through TestClient (issue #20): a flow set by the lease holder and reported,
its refusals (no lease, bad rates, no pump, E-stop), a pump that stops answering (503 and a
``pump_fault`` event), the E-stop stopping the pump, and shutdown stopping it."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from backend.service import create_app
from backend.settings import Settings
from hardware.sim.pump import SimPump
from hardware.sim.scenes import flow_channel
from tests.backend.fakes import make_rig
from tests.backend.service.support import OP, client_for, poll

ANYONE = {"X-Client-Id": "anyone"}


@contextmanager
def pump_client(tmp: Path) -> Iterator[tuple[TestClient, SimPump]]:
    settings = Settings(data_dir=tmp, frontend_dir=tmp / "frontend")
    world = flow_channel(0).world
    rig = make_rig(settings, world)
    pump = SimPump(world)
    rig.pump, rig.channel_area_um2, rig.max_pump_rate_ul_min = pump, pump.channel.area_um2, 2.0
    with TestClient(create_app(settings, rig)) as client:
        yield client, pump


def kinds(c: TestClient) -> list[str]:
    return [e["kind"] for e in c.get("/api/events").json()]


def test_a_flow_is_set_reported_and_logged(tmp_path: Path) -> None:
    with pump_client(tmp_path) as (c, pump):
        assert c.get("/api/pump").json() == {"present": True, "rate_ul_min": 0.0,
            "running": False, "ok": True, "fault": None, "mean_speed_um_s": 0.0,
            "max_rate_ul_min": 2.0}  # fmt: skip
        assert c.post("/api/lease", json={}, headers=OP).status_code == 200
        r = c.put("/api/pump", json={"rate_ul_min": 0.54}, headers=OP)
        assert r.status_code == 200, r.text
        body = r.json()
        assert body["running"] and body["rate_ul_min"] == 0.54
        assert body["mean_speed_um_s"] == pytest.approx(300.0)  # 0.54 µL/min through 150×200 µm²
        assert pump.mean_speed_um_s == pytest.approx(300.0)  # the simulated channel flows
        assert c.get("/api/pump").json() == body
        r = c.put("/api/pump", json={"rate_ul_min": 0}, headers=OP)
        assert r.status_code == 200 and not r.json()["running"]
        assert "control" in kinds(c)


def test_refusals(tmp_path: Path) -> None:
    with pump_client(tmp_path) as (c, pump):
        assert c.put("/api/pump", json={"rate_ul_min": 1}, headers=ANYONE).status_code == 403
        assert c.post("/api/lease", json={}, headers=OP).status_code == 200
        for bad in ({"rate_ul_min": 2.5}, {"rate_ul_min": -3}, {"rate_ul_min": 1e6},
                    {"rate_ul_min": "fast"}, {}, {"rate_ul_min": 1, "units": "UM"}):  # fmt: skip
            assert c.put("/api/pump", json=bad, headers=OP).status_code == 422, bad
        r = c.put("/api/pump", content='{"rate_ul_min": NaN}', headers=OP)
        assert r.status_code == 422
        r = c.put("/api/pump", json={"rate_ul_min": 2.5}, headers=OP)
        assert "outside ±2 µL/min" in r.json()["detail"]
        assert not pump.status().running


def test_a_rig_without_a_pump(tmp_path: Path) -> None:
    with client_for(tmp_path) as c:
        assert c.get("/api/pump").json()["present"] is False
        assert c.post("/api/lease", json={}, headers=OP).status_code == 200
        r = c.put("/api/pump", json={"rate_ul_min": 1}, headers=OP)
        assert r.status_code == 409 and "no pump" in r.json()["detail"]


def test_a_pump_that_stops_answering_is_a_503_and_a_fault_event(tmp_path: Path) -> None:
    with pump_client(tmp_path) as (c, pump):
        assert c.post("/api/lease", json={}, headers=OP).status_code == 200
        pump.dead = True
        r = c.put("/api/pump", json={"rate_ul_min": 1}, headers=OP)
        assert r.status_code == 503 and "pump fault" in r.json()["detail"]
        poll(lambda: "pump_fault" in kinds(c))
        out = c.get("/api/pump").json()
        assert not out["ok"] and "no reply" in out["fault"]


def test_the_estop_stops_the_pump_and_refuses_a_new_flow(tmp_path: Path) -> None:
    with pump_client(tmp_path) as (c, pump):
        assert c.post("/api/lease", json={}, headers=OP).status_code == 200
        assert c.put("/api/pump", json={"rate_ul_min": 1.5}, headers=OP).status_code == 200
        assert c.post("/api/estop", headers=ANYONE).is_success  # viewers may press it
        poll(lambda: not c.get("/api/pump").json()["running"])
        assert pump.mean_speed_um_s == 0.0
        poll(lambda: "pump_stopped" in kinds(c))
        r = c.put("/api/pump", json={"rate_ul_min": 1}, headers=OP)
        assert r.status_code == 409 and "E-stop" in r.json()["detail"]
        assert c.post("/api/estop/clear", headers=OP).is_success
        assert c.put("/api/pump", json={"rate_ul_min": 1}, headers=OP).status_code == 200


def test_shutdown_stops_the_pump(tmp_path: Path) -> None:
    with pump_client(tmp_path) as (c, pump):
        assert c.post("/api/lease", json={}, headers=OP).status_code == 200
        assert c.put("/api/pump", json={"rate_ul_min": 1.5}, headers=OP).status_code == 200
    assert not pump.status().running and pump.closed


def test_a_protocol_sets_each_trial_s_flow_through_the_rig_s_pump(tmp_path: Path) -> None:
    with pump_client(tmp_path) as (c, pump):
        rates: list[float] = []
        real = pump.set_flow

        def recorded(rate: float) -> None:
            rates.append(rate)
            real(rate)

        pump.set_flow = recorded  # type: ignore[method-assign,assignment]
        assert c.post("/api/lease", json={}, headers=OP).status_code == 200
        trial = {"targets": [[800, 200]], "flow_ul_min": 1.5, "stop": {"time_limit_s": 5}}
        r = c.post("/api/protocols", json={"name": "flow", "trials": [trial]}, headers=OP)
        assert r.status_code == 201, r.text
        pid = r.json()["id"]
        ended = ("completed", "stopped", "aborted")
        poll(lambda: c.get(f"/api/protocols/{pid}").json()["progress"]["state"] in ended, 60)
        assert rates[0] == 1.5 and pump.status().rate_ul_min == 0.0  # set, then stopped
        too_much = {"name": "flow", "trials": [{**trial, "flow_ul_min": 5.0}]}  # over 2 µL/min
        r = c.post("/api/protocols", json=too_much, headers=OP)
        assert r.status_code == 422, r.text
