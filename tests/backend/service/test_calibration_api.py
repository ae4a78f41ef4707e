"""``/api/calibration/speed`` on the sim test rig (issue #17's speed-model wizard): a sweep
through the runner's own frames recovers the simulator's κ and f_so, Accept puts the fit into
the navigator, the simulator, the next run's parameters and the saved state (for this rig
only), the E-stop ends a sweep with the coils at zero, and refusals say why.

The rig's camera is in lockstep (each read is the world's next frame, capture times are
simulated), so the measured speeds do not depend on how busy the machine is."""

from __future__ import annotations

import json
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient

from backend.loop.contract import SpeedModel
from backend.service.app import create_app
from backend.settings import Settings
from hardware.sim.coils import SimCoils
from hardware.sim.robot import PRESETS
from tests.backend.fakes import StraightLinePipeline, make_rig, small_world
from tests.backend.service.support import OP, poll, service

CENTRE = (600.0, 150.0)  # clear of both cells, 590 px from either side wall
SWEEP = {"frequencies_hz": [10, 20, 30, 40, 50, 60, 70, 80], "frames": 12, "settle_frames": 2}
TRUTH = PRESETS["no-flow-35hz"]  # the test world's robot


@contextmanager
def lockstep_client(tmp: Path) -> Iterator[TestClient]:
    settings = Settings(data_dir=tmp, frontend_dir=tmp / "frontend")
    world = small_world(size=(1200, 300))
    world.robot.pos[:] = CENTRE
    with TestClient(create_app(settings, make_rig(settings, world, mode="lockstep"))) as c:
        yield c


def armed(c: TestClient) -> None:
    assert c.post("/api/lease", json={}, headers=OP).status_code == 200
    x, y = (float(v) for v in service(c).rig.world.robot.pos)  # type: ignore[union-attr]
    assert c.post("/api/robot", json={"x": x, "y": y}, headers=OP).is_success


def wait_phase(c: TestClient, *phases: str) -> dict[str, Any]:
    def reached() -> dict[str, Any] | None:
        doc: dict[str, Any] = c.get("/api/calibration/speed").json()
        return doc if doc["phase"] in phases else None

    result: dict[str, Any] = poll(reached, 90)
    return result


def test_a_sweep_fits_the_simulators_model_and_accept_puts_it_to_use(tmp_path: Path) -> None:
    with lockstep_client(tmp_path) as c:
        svc = service(c)
        before = c.get("/api/calibration/speed").json()
        assert before["phase"] == "idle" and before["model"] is None
        assert before["reference"]["step_out_hz"] == 60.0  # Fig. 8D
        armed(c)
        r = c.post("/api/calibration/speed", json=SWEEP, headers=OP)
        assert r.status_code == 200, r.text
        assert r.json()["phase"] == "running" and r.json()["radius_um"] == TRUTH.radius_um
        done = wait_phase(c, "fitted", "failed")
        assert done["phase"] == "fitted", done["error"]
        assert [s["frequency_hz"] for s in done["samples"]] == SWEEP["frequencies_hz"]
        assert [s["frames"] for s in done["samples"]] == [12] * 8
        measured = np.array([s["speed_um_s"] for s in done["samples"]])
        sync = measured[:5] / (2 * np.pi * TRUTH.radius_um * np.array([10, 20, 30, 40, 50]))
        assert sync == pytest.approx(TRUTH.kappa, rel=0.05)  # below step-out: v = κ·2πR·f
        fit = done["fit"]
        assert fit["kappa"] == pytest.approx(TRUTH.kappa, rel=0.05)
        assert fit["step_out_hz"] == pytest.approx(TRUTH.step_out_hz, rel=0.05)
        assert isinstance(svc.rig.coils, SimCoils)
        assert svc.rig.coils.last_command.is_off and not svc.runner.status.coils_active
        assert svc.runner.field_test is None

        r = c.post("/api/calibration/speed/accept", headers=OP)
        assert r.status_code == 200, r.text
        model = r.json()["model"]
        assert (model["kappa"], model["step_out_hz"]) == (fit["kappa"], fit["step_out_hz"])
        assert r.json()["phase"] == "idle" and r.json()["fit"] is None
        assert c.get("/api/state").json()["speed_model"]["kappa"] == fit["kappa"]
        pipeline = svc.runner.pipeline
        assert isinstance(pipeline, StraightLinePipeline)
        assert pipeline.speed_model == SpeedModel(
            fit["kappa"], fit["step_out_hz"], TRUTH.radius_um, model["fitted_at"]
        )  # the navigator's v_m
        world = svc.rig.world
        assert world is not None  # the simulator rolls by the fit
        assert (world.robot.params.kappa, world.robot.params.step_out_hz) == (
            fit["kappa"], fit["step_out_hz"],
        )  # fmt: skip
        run = c.post("/api/runs", json={"kind": "manual"}, headers=OP).json()["run_id"]
        assert c.get(f"/api/runs/{run}").json()["params"]["speed_model"]["kappa"] == fit["kappa"]
        assert c.post("/api/runs/current/stop", headers=OP).status_code == 200
        kinds = [e["kind"] for e in c.get("/api/events").json()]
        assert kinds.count("speed_calibration") == 3  # started, fitted, accepted
        assert "field_test" not in kinds  # the steps are the sweep's, not field tests
    with lockstep_client(tmp_path) as c:  # kept for this rig across a restart
        assert c.get("/api/calibration/speed").json()["model"]["kappa"] == fit["kappa"]
        world = service(c).rig.world
        assert world is not None and world.robot.params.kappa == fit["kappa"]
        assert c.post("/api/lease", json={}, headers=OP).status_code == 200
        r = c.delete("/api/calibration/speed/model", headers=OP)
        assert r.status_code == 200 and r.json()["model"] is None
        assert world.robot.params.kappa == TRUTH.kappa  # the simulator's own again
        assert c.get("/api/state").json()["speed_model"] is None


def test_the_model_is_kept_for_its_own_rig_only(tmp_path: Path) -> None:
    saved = {"kappa": 0.05, "step_out_hz": 50.0, "radius_um": 5.0, "rig": "another rig"}
    (tmp_path / "operator_state.json").write_text(json.dumps({"v": 1, "speed_model": saved}))
    with lockstep_client(tmp_path) as c:
        assert c.get("/api/calibration/speed").json()["model"] is None
        world = service(c).rig.world
        assert world is not None and world.robot.params.kappa == TRUTH.kappa


def test_the_estop_ends_a_sweep_with_the_coils_at_zero(tmp_path: Path) -> None:
    with lockstep_client(tmp_path) as c:
        armed(c)
        long = {**SWEEP, "frames": 400, "frequencies_hz": [10, 11, 12, 13, 14, 15]}
        assert c.post("/api/calibration/speed", json=long, headers=OP).status_code == 200
        svc = service(c)
        poll(lambda: svc.runner.field_test is not None)  # a step holds the coils
        assert c.post("/api/estop", headers=OP).status_code == 200
        done = wait_phase(c, "failed", "fitted")
        assert done["phase"] == "failed" and "E-stop" in done["error"], done
        assert done["fit"] is None
        assert isinstance(svc.rig.coils, SimCoils) and svc.rig.coils.last_command.is_off
        assert svc.runner.field_test is None and not svc.runner.status.coils_active
        r = c.post("/api/calibration/speed/accept", headers=OP)
        assert r.status_code == 409 and "no fitted speed model" in r.json()["detail"]
        r = c.post("/api/calibration/speed", json=SWEEP, headers=OP)
        assert r.status_code == 409 and "E-stop" in r.json()["detail"]
        assert c.post("/api/calibration/speed/discard", headers=OP).json()["phase"] == "idle"


def test_a_cancel_zeroes_at_once_and_refusals_say_why(tmp_path: Path) -> None:
    with lockstep_client(tmp_path) as c:
        viewer = {"X-Client-Id": "viewer"}
        assert c.post("/api/calibration/speed", json=SWEEP, headers=viewer).status_code == 403
        assert c.post("/api/lease", json={}, headers=OP).status_code == 200
        r = c.post("/api/calibration/speed", json=SWEEP, headers=OP)
        assert r.status_code == 409 and r.json()["detail"] == "select the robot first"
        for bad in (
            {"frequencies_hz": [10, 20]},
            {"frequencies_hz": [10, 10, 10, 20]},
            {"frequencies_hz": [10, 20, 200]},
            {"frequencies_hz": [0, 10, 20]},
            {"amplitude_mt": 0},
            {"frames": 2},
            {"rate": 3},
        ):
            r = c.post("/api/calibration/speed", json=bad, headers=OP)
            assert r.status_code == 422, (bad, r.text)
        armed(c)
        field = {"uniform_mt": [1.0, 0.0, 0.0], "seconds": 5.0}
        assert c.post("/api/field", json=field, headers=OP).status_code == 200
        r = c.post("/api/calibration/speed", json=SWEEP, headers=OP)
        assert r.status_code == 409 and "field test holds the coils" in r.json()["detail"]
        assert c.delete("/api/field", headers=OP).status_code == 200
        long = {**SWEEP, "frames": 400, "frequencies_hz": [10, 11, 12]}
        assert c.post("/api/calibration/speed", json=long, headers=OP).status_code == 200
        r = c.post("/api/calibration/speed", json=long, headers=OP)
        assert r.status_code == 409 and "already running" in r.json()["detail"]
        r = c.post("/api/field", json=field, headers=OP)  # the sweep's coils are its own
        assert r.status_code == 409 and "speed calibration is running" in r.json()["detail"]
        r = c.post("/api/calibration/speed/discard", headers=OP)
        assert r.status_code == 409 and "cancel it first" in r.json()["detail"]
        svc = service(c)
        poll(lambda: svc.runner.field_test is not None)
        assert c.delete("/api/calibration/speed", headers=OP).status_code == 200
        assert svc.runner.field_test is None  # zeroed by the cancel itself
        assert isinstance(svc.rig.coils, SimCoils) and svc.rig.coils.last_command.is_off
        done = wait_phase(c, "failed", "fitted")
        assert done["phase"] == "failed" and done["error"] == "cancelled by op1@testclient", done
        assert c.delete("/api/calibration/speed", headers=OP).status_code == 200  # no-op


def test_a_robot_lost_mid_sweep_fails_it_with_the_coils_at_zero(tmp_path: Path) -> None:
    with lockstep_client(tmp_path) as c:
        armed(c)
        svc = service(c)
        pipeline = svc.runner.pipeline
        assert isinstance(pipeline, StraightLinePipeline)
        long = {**SWEEP, "frames": 400, "frequencies_hz": [10, 11, 12]}
        assert c.post("/api/calibration/speed", json=long, headers=OP).status_code == 200
        poll(lambda: svc.runner.field_test is not None)
        pipeline.hide_robot = True  # the tracker loses it
        done = wait_phase(c, "failed", "fitted")
        assert done["phase"] == "failed" and done["error"].startswith("robot lost at 1"), done
        assert isinstance(svc.rig.coils, SimCoils) and svc.rig.coils.last_command.is_off
        assert svc.runner.field_test is None and not svc.runner.status.coils_active
        events = c.get("/api/events").json()
        ours = [e for e in events if e["kind"] == "speed_calibration"]
        assert "failed: robot lost" in ours[-1]["message"] and ours[-1]["severity"] == "warning"
