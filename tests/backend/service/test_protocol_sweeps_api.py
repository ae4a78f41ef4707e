"""The built-in characterisation protocols through ``/api/protocols`` on the sim test rig
(issue #20's "done when"): the speed protocol recovers the simulator's slope and step-out
within 5 % (Fig. 8D), the flow protocol its flow coupling within 10 % (Fig. 8G), each with
its report (parameters with standard errors, points as CSV and Parquet, the figure as SVG
and PDF); the coils are at zero between steps and at the end, the pump stopped, and the
E-stop aborts a sweep.

The rig's camera is in lockstep (each read is the world's next frame, times are the world's
steps), so the measured speeds do not depend on how busy the machine is; few steps, short
legs."""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pyarrow.parquet as pq
import pytest
from fastapi.testclient import TestClient

from backend.service.app import create_app
from backend.settings import Settings
from hardware.sim.coils import SimCoils
from hardware.sim.pump import SimPump
from hardware.sim.robot import PRESETS, rolling_speed
from hardware.sim.scenes import flow_channel
from tests.backend.fakes import make_rig, small_world
from tests.backend.service.support import OP, poll, service

CENTRE = (600.0, 150.0)  # clear of both cells, 590 px from either side wall
SPEED = {
    "kind": "speed", "name": "speed vs frequency", "robot": {"rule": "nearest", "at": CENTRE},
    "frequencies_hz": [10, 20, 30, 40, 50, 60, 70, 80], "frames": 12, "settle_frames": 2,
}  # fmt: skip
ENDED = ("completed", "stopped", "aborted")


class CoilLog(SimCoils):
    """The sim coils, keeping every command sent (to see them at zero between steps)."""

    def __init__(self, coils: SimCoils) -> None:
        super().__init__(coils.world)
        self.sent: list[bool] = []  # True: a field, False: zero

    def apply(self, command: Any) -> None:
        self.sent.append(not command.is_off)
        super().apply(command)

    def zero(self) -> None:
        self.sent.append(False)
        super().zero()


@contextmanager
def speed_client(tmp: Path) -> Iterator[TestClient]:
    settings = Settings(data_dir=tmp, frontend_dir=tmp / "frontend")
    world = small_world(size=(1200, 300))
    world.robot.pos[:] = CENTRE
    rig = make_rig(settings, world, mode="lockstep")
    assert isinstance(rig.coils, SimCoils)
    rig.coils = CoilLog(rig.coils)
    with TestClient(create_app(settings, rig)) as c:
        yield c


@contextmanager
def flow_client(tmp: Path) -> Iterator[tuple[TestClient, SimPump]]:
    settings = Settings(data_dir=tmp, frontend_dir=tmp / "frontend")
    world = flow_channel(0).world
    rig = make_rig(settings, world, mode="lockstep")
    pump = SimPump(world)
    rig.pump, rig.channel_area_um2, rig.max_pump_rate_ul_min = pump, pump.channel.area_um2, 10.0
    rig.flow_profile = pump.profile
    with TestClient(create_app(settings, rig)) as c:
        yield c, pump


def start(c: TestClient, body: dict[str, Any]) -> int:
    assert c.post("/api/lease", json={}, headers=OP).status_code == 200
    r = c.post("/api/protocols", json=body, headers=OP)
    assert r.status_code == 201, r.text
    pid: int = r.json()["id"]
    return pid


def ended(c: TestClient, pid: int) -> dict[str, Any]:
    def done() -> dict[str, Any] | None:
        body: dict[str, Any] = c.get(f"/api/protocols/{pid}").json()
        return body if body["progress"]["state"] in ENDED else None

    result: dict[str, Any] = poll(done, 90)
    return result


def param(report: dict[str, Any], name: str, frequency: float | None = None) -> dict[str, Any]:
    (p,) = [p for p in report["parameters"]
            if p["name"] == name and p["frequency_hz"] == frequency]  # fmt: skip
    return p


def test_the_speed_protocol_recovers_the_simulators_slope_and_step_out(tmp_path: Path) -> None:
    truth = PRESETS["no-flow-35hz"]  # the test world's robot
    with speed_client(tmp_path) as c:
        pid = start(c, SPEED)
        record = ended(c, pid)
        progress = record["progress"]
        assert progress["state"] == "completed", progress["reason"]
        assert (progress["kind"], progress["n_repeats"], progress["done"]) == ("speed", 8, 8)
        steps = progress["attempts"]
        assert [a["outcome"] for a in steps] == ["success"] * 8
        assert steps[0]["reason"].startswith("10 Hz: ") and steps[0]["run_id"] is None
        report = c.get(f"/api/protocols/{pid}/report").json()
        assert report["kind"] == "speed" and report["fit_error"] is None
        slope = truth.kappa * 2 * math.pi * truth.radius_um  # [µm/s per Hz]
        assert param(report, "slope")["value"] == pytest.approx(slope, rel=0.05)
        assert param(report, "kappa")["value"] == pytest.approx(truth.kappa, rel=0.05)
        f_so = param(report, "step_out")
        assert f_so["value"] == pytest.approx(truth.step_out_hz, rel=0.05)
        assert 0 < f_so["stderr"] < 0.05 * truth.step_out_hz  # an uncertainty, and a small one
        assert [r["frequency_hz"] for r in report["rows"]] == SPEED["frequencies_hz"]
        svc = service(c)
        coils = svc.rig.coils
        assert isinstance(coils, CoilLog)
        fields = [on for i, on in enumerate(coils.sent) if on and not coils.sent[i - 1]]
        assert len(fields) == 8  # one field per step, each after a zero: coils at zero between
        assert not coils.sent[-1] and coils.last_command.is_off
        assert svc.runner.field_test is None and svc.runner.status.run_id is None
        assert svc.store.protocol_runs(pid) == []  # the steps are field tests, not runs
        files(c, pid, ["protocol_id", "frequency_hz", "heading_rad", "speed_um_s", "frames"], 8)


def files(c: TestClient, pid: int, columns: list[str], n: int) -> None:
    r = c.get(f"/api/protocols/{pid}/report.csv")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/csv")
    table = list(csv.reader(io.StringIO(r.text)))
    assert table[0] == columns and len(table) == n + 1
    parquet = pq.read_table(io.BytesIO(c.get(f"/api/protocols/{pid}/report.parquet").content))
    assert parquet.column_names == columns and parquet.num_rows == n
    svg = c.get(f"/api/protocols/{pid}/figure.svg")
    assert svg.headers["content-type"] == "image/svg+xml" and b"<svg" in svg.content
    assert c.get(f"/api/protocols/{pid}/figure.pdf").content.startswith(b"%PDF")


def test_the_flow_protocol_recovers_the_simulators_flow_coupling(tmp_path: Path) -> None:
    truth = PRESETS["flow-40hz"]  # the channel's robot
    with flow_client(tmp_path) as (c, pump):
        per_um_s = pump.channel.mean_speed_um_s(1.0)  # ū [µm/s] of 1 µL/min
        rates = [round(u / per_um_s, 4) for u in (0.0, 300.0, 600.0)]
        robot = service(c).rig.world.robot.pos  # type: ignore[union-attr]
        body = {"kind": "flow", "name": "velocity vs flow", "rates_ul_min": rates,
                "frequencies_hz": [40], "frames": 10, "settle_frames": 2,
                "robot": {"rule": "nearest", "at": [float(robot[0]), float(robot[1])]}}  # fmt: skip
        pid = start(c, body)
        progress = ended(c, pid)["progress"]
        assert progress["state"] == "completed", progress["reason"]
        assert [a["outcome"] for a in progress["attempts"]] == ["success"] * 3
        report = c.get(f"/api/protocols/{pid}/report").json()
        coupling = param(report, "coupling")
        assert coupling["value"] == pytest.approx(truth.flow_coupling, rel=0.10)  # the issue's
        assert coupling["stderr"] is not None and coupling["stderr"] > 0
        v_roll = param(report, "v_roll", 40.0)["value"]
        assert v_roll == pytest.approx(rolling_speed(truth, 40.0), rel=0.05)
        assert param(report, "profile")["value"] == pytest.approx(1.5, rel=0.02)  # on the axis
        legs = [(r["rate_ul_min"], r["leg"]) for r in report["rows"]]
        assert legs == [(q, leg) for q in rates for leg in ("upstream", "downstream")]
        assert not pump.status().running and pump.mean_speed_um_s == 0.0  # stopped at the end
        svc = service(c)
        assert isinstance(svc.rig.coils, SimCoils) and svc.rig.coils.last_command.is_off
        columns = ["protocol_id", "rate_ul_min", "mean_speed_um_s", "frequency_hz", "leg",
                   "heading_rad", "velocity_um_s", "profile", "frames"]  # fmt: skip
        files(c, pid, columns, 6)


def test_the_estop_aborts_a_sweep_and_stops_the_pump(tmp_path: Path) -> None:
    with flow_client(tmp_path) as (c, pump):
        robot = service(c).rig.world.robot.pos  # type: ignore[union-attr]
        body = {"kind": "flow", "name": "long", "rates_ul_min": [0.5, 1.0], "frames": 2000,
                "robot": {"rule": "nearest", "at": [float(robot[0]), float(robot[1])]}}  # fmt: skip
        assert c.post("/api/lease", json={}, headers=OP).status_code == 200
        fast = {**body, "rates_ul_min": [0, 20]}  # beyond the rig's ±10 µL/min
        r = c.post("/api/protocols", json=fast, headers=OP)
        assert r.status_code == 422 and "outside ±10 µL/min" in r.json()["detail"]
        pid = start(c, body)
        svc = service(c)
        poll(lambda: svc.runner.field_test is not None and pump.status().running)
        assert c.post("/api/estop", headers={"X-Client-Id": "viewer"}).status_code == 200
        progress = ended(c, pid)["progress"]
        assert progress["state"] == "aborted" and progress["reason"].startswith("E-stop")
        (step,) = progress["attempts"]
        assert step["outcome"] == "aborted" and step["reason"].startswith("0.5 µL/min, 40 Hz")
        assert not pump.status().running and svc.runner.field_test is None
        assert isinstance(svc.rig.coils, SimCoils) and svc.rig.coils.last_command.is_off
        report = c.get(f"/api/protocols/{pid}/report").json()
        assert report["parameters"] == [] and "need" in report["fit_error"]


def test_skip_and_pause_end_the_step_under_way_and_bad_sweeps_get_a_422(tmp_path: Path) -> None:
    with speed_client(tmp_path) as c:
        assert c.post("/api/lease", json={}, headers=OP).status_code == 200
        for bad, reason in (
            ({**SPEED, "frequencies_hz": [10, 20]}, "frequencies_hz"),
            ({**SPEED, "frequencies_hz": [10, 10, 20]}, "distinct"),
            ({**SPEED, "frames": 2}, "frames"),
            ({**SPEED, "kind": "sped"}, "does not match any of the expected tags"),
        ):
            r = c.post("/api/protocols", json=bad, headers=OP)
            assert r.status_code == 422 and reason in r.text, (bad, r.text)
        flow = {"kind": "flow", "name": "no pump", "rates_ul_min": [0, 1]}
        r = c.post("/api/protocols", json=flow, headers=OP)
        assert r.status_code == 422 and "needs a pump" in r.json()["detail"]
        outside = {**SPEED, "robot": {"rule": "nearest", "at": [5000, 10]}}
        r = c.post("/api/protocols", json=outside, headers=OP)
        assert r.status_code == 422 and "robot.at" in r.json()["detail"]

        slow = {**SPEED, "frequencies_hz": [10, 20, 30], "frames": 1500}
        pid = start(c, slow)
        svc = service(c)
        poll(lambda: svc.runner.field_test is not None)  # the first step holds the coils
        r = c.post("/api/calibration/speed", json={"frequencies_hz": [10, 20, 30]}, headers=OP)
        assert r.status_code == 409 and f"protocol {pid} is running" in r.json()["detail"]
        assert c.post(f"/api/protocols/{pid}/pause", headers=OP).status_code == 200
        poll(lambda: c.get(f"/api/protocols/{pid}").json()["progress"]["state"] == "paused")
        assert svc.runner.field_test is None  # the step ended at once, coils at zero
        assert c.post(f"/api/protocols/{pid}/skip", headers=OP).status_code == 200
        assert c.post(f"/api/protocols/{pid}/resume", headers=OP).status_code == 200
        poll(lambda: c.get(f"/api/protocols/{pid}").json()["progress"]["attempts"])
        assert c.post(f"/api/protocols/{pid}/abort", headers=OP).status_code == 200
        progress = ended(c, pid)["progress"]
        assert progress["state"] == "aborted"
        first = progress["attempts"][0]
        assert (first["repeat"], first["outcome"]) == (0, "skipped")
        assert svc.runner.field_test is None and not svc.runner.status.coils_active


def test_a_protocol_waits_for_the_speed_wizard_s_sweep(tmp_path: Path) -> None:
    with speed_client(tmp_path) as c:
        assert c.post("/api/lease", json={}, headers=OP).status_code == 200
        assert c.post("/api/robot", json={"x": CENTRE[0], "y": CENTRE[1]}, headers=OP).is_success
        sweep = {"frequencies_hz": [10, 11, 12], "frames": 400}
        assert c.post("/api/calibration/speed", json=sweep, headers=OP).status_code == 200
        r = c.post("/api/protocols", json=SPEED, headers=OP)
        assert r.status_code == 409 and "speed calibration is running" in r.json()["detail"]
        assert c.delete("/api/calibration/speed", headers=OP).status_code == 200
