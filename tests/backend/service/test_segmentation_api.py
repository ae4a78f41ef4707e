"""``/api/segmentation`` through TestClient on the sim test world with the product's vision
pipeline (issue #17 item 4): live changes that the next frames show, the lease, 422s that
change nothing, the auto, the mask a viewer sees, the run record and restarts on the same and
on a changed rig."""

from __future__ import annotations

import json
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from fastapi.testclient import TestClient
from numpy.typing import NDArray

from backend.loop.pipeline import build_pipeline
from backend.service import create_app
from backend.settings import Settings
from tests.backend.fakes import START, make_rig
from tests.backend.service.support import OP, client_for, poll, service

VIEWER = {"X-Client-Id": "viewer"}


@contextmanager
def vision_client(tmp: Path, **rig_segmentation: Any) -> Iterator[TestClient]:
    """The test world (two cells of 707 and 1257 px², the robot of 201 px²) seen by the
    product's vision pipeline; ``rig_segmentation`` is the rig config's ``[segmentation]``."""
    settings = Settings(data_dir=tmp, frontend_dir=tmp / "frontend")
    rig = replace(
        make_rig(settings), pipeline_factory=build_pipeline, segmentation=rig_segmentation
    )
    with TestClient(create_app(settings, rig)) as client:
        yield client


def png(r: Any) -> NDArray[np.uint8]:
    image = cv2.imdecode(np.frombuffer(r.content, np.uint8), cv2.IMREAD_UNCHANGED)
    assert image is not None, "not a PNG"
    return np.asarray(image, np.uint8)


def objects_after(c: TestClient, seq: int) -> int:
    """The object count of a frame at least two frames after ``seq``."""

    def newer() -> Any:
        seg = c.get("/api/segmentation").json()
        return seg["seq"] > seq + 2 and seg["objects"] is not None and seg

    return int(poll(newer)["objects"])


def test_a_change_reaches_the_next_frames_and_the_next_run(tmp_path: Path) -> None:
    with vision_client(tmp_path) as c:
        seg = c.get("/api/segmentation").json()
        assert seg["settings"] == seg["rig"] == {
            "polarity": "dark", "method": "otsu", "threshold": 128, "min_area": 30.0, "grid": 24,
            "flat_field": 0.0,
        }  # fmt: skip
        assert objects_after(c, seg["seq"]) == 3  # two cells and the unselected robot
        assert seg["level"] is None or 0 < seg["level"] < 255
        assert c.post("/api/lease", json={}, headers=OP).status_code == 200
        r = c.put("/api/segmentation", json={"min_area": 1000}, headers=OP)
        assert r.status_code == 200, r.text
        assert r.json()["settings"]["min_area"] == 1000.0
        assert r.json()["settings"]["method"] == "otsu"  # the others stay
        assert objects_after(c, r.json()["seq"]) == 1  # only the 1257 px² cell is left
        r = c.put("/api/segmentation", json={"polarity": "bright"}, headers=OP)
        assert objects_after(c, r.json()["seq"]) == 0  # the background is no object
        r = c.put("/api/segmentation", json={"polarity": "dark", "method": "fixed",
                                             "threshold": 5}, headers=OP)  # fmt: skip
        assert objects_after(c, r.json()["seq"]) == 0  # nothing is that dark
        assert c.get("/api/segmentation").json()["level"] == 5
        events = c.get("/api/events").json()
        assert any(e["data"].get("action") == "segmentation" for e in events if e["data"])
        flat = {"method": "otsu", "min_area": 30, "flat_field": 150}
        r = c.put("/api/segmentation", json=flat, headers=OP)
        assert objects_after(c, r.json()["seq"]) == 3  # the lamp is even: the same objects
        c.put("/api/segmentation", json={"min_area": 100}, headers=OP)
        assert c.post("/api/robot", json={"x": START[0], "y": START[1]}, headers=OP).is_success
        run = c.post("/api/runs", json={"kind": "manual"}, headers=OP).json()["run_id"]
        recorded = c.get(f"/api/runs/{run}").json()["params"]["segmentation"]
        assert recorded == {"polarity": "dark", "method": "otsu", "threshold": 5,
                            "min_area": 100.0, "grid": 24, "flat_field": 150.0}  # fmt: skip


def test_viewers_and_bad_values_change_nothing(tmp_path: Path) -> None:
    with vision_client(tmp_path) as c:
        before = c.get("/api/segmentation").json()["settings"]
        r = c.put("/api/segmentation", json={"threshold": 50}, headers=VIEWER)
        assert r.status_code == 403 and "lease" in r.json()["detail"]
        assert c.post("/api/segmentation/auto", headers=VIEWER).status_code == 403
        assert c.post("/api/lease", json={}, headers=OP).status_code == 200
        bad = {
            '{"threshold": 256}': "less than or equal to 255",
            '{"threshold": 1.5}': "integer",
            '{"min_area": -1}': "greater than or equal to 0",
            '{"min_area": 1e309}': "finite",
            '{"min_area": NaN}': "",
            '{"grid": 1}': "greater than or equal to 2",
            '{"flat_field": -5}': "greater than or equal to 0",
            '{"flat_field": 1e9}': "less than or equal to 3000",
            '{"polarity": "grey"}': "dark",
            '{"method": "otsu2"}': "triangle",
            '{"colour": 1}': "Extra inputs",
            "[1]": "",
        }
        for body, why in bad.items():
            headers = {**OP, "Content-Type": "application/json"}
            r = c.put("/api/segmentation", content=body, headers=headers)
            assert r.status_code == 422, (body, r.text)
            assert why in r.text, (body, r.text)
        assert c.get("/api/segmentation").json()["settings"] == before


def test_auto_picks_the_sim_worlds_polarity_and_applies_it(tmp_path: Path) -> None:
    with vision_client(tmp_path) as c:
        assert c.post("/api/lease", json={}, headers=OP).status_code == 200
        c.put("/api/segmentation", json={"polarity": "bright", "method": "fixed"}, headers=OP)
        r = c.post("/api/segmentation/auto", headers=OP)
        assert r.status_code == 200, r.text
        auto = r.json()
        assert auto["chosen"]["polarity"] == "dark" and auto["chosen"]["objects"] == 3
        assert len(auto["candidates"]) == 4
        refused = [x for x in auto["candidates"] if x["refused"]]
        assert {x["polarity"] for x in refused} == {"bright"}  # the background is the majority
        settings = auto["segmentation"]["settings"]
        assert (settings["polarity"], settings["method"]) == ("dark", auto["chosen"]["method"])
        assert settings["threshold"] == auto["chosen"]["level"]
        assert objects_after(c, auto["segmentation"]["seq"]) == 3
        events = c.get("/api/events").json()
        assert any(e["data"].get("action") == "segmentation_auto" for e in events if e["data"])


def test_the_mask_is_the_frames_foreground_for_the_viewer_that_asks(tmp_path: Path) -> None:
    with vision_client(tmp_path) as c:
        r = c.get("/api/segmentation/mask", headers=VIEWER)  # no lease needed to look
        assert r.status_code == 200 and r.headers["content-type"] == "image/png"
        mask = png(r)
        assert mask.shape == (300, 400)  # the stream's size (the frame's: under the cap)
        assert int(r.headers["X-Objects"]) == 3
        on = mask > 0
        assert 0.01 < on.mean() < 0.1  # two cells and a robot on 400 × 300 px
        assert on[52:69, 52:69].mean() > 0.3 and on[60, 320]  # the robot, a cell
        assert not on[130:170, 180:220].any()  # the background between them
        seq = int(r.headers["X-Frame-Seq"])
        r = c.get("/api/segmentation/mask", params={"view": "overlay", "after": seq})
        assert int(r.headers["X-Frame-Seq"]) > seq  # a newer frame's, never the same again
        tint = png(r)
        assert tint.shape == (300, 400, 4)
        assert tint[60, 320, 3] > 0 and tint[150, 200, 3] == 0  # see-through off the objects
        assert c.post("/api/lease", json={}, headers=OP).status_code == 200
        c.put("/api/segmentation", json={"min_area": 1000}, headers=OP)

        def one_object() -> Any:
            r = c.get("/api/segmentation/mask")
            return r.headers["X-Objects"] == "1" and r

        r = poll(one_object)
        mask = png(r)
        assert mask[52:69, 52:69].any()  # the mask still shows what the threshold found
        for bad in ({"view": "x"}, {"after": -2}):
            assert c.get("/api/segmentation/mask", params=bad).status_code == 422


def test_saved_per_rig_and_dropped_when_the_rigs_own_changed(tmp_path: Path) -> None:
    tuned = {"polarity": "dark", "method": "fixed", "threshold": 90, "min_area": 200.0, "grid": 16,
             "flat_field": 120.0}  # fmt: skip
    with vision_client(tmp_path) as c:
        assert c.post("/api/lease", json={}, headers=OP).status_code == 200
        assert c.put("/api/segmentation", json=tuned, headers=OP).status_code == 200
        assert service(c).saver.save(force=True)
    saved = json.loads((tmp_path / "operator_state.json").read_text())["segmentation"]
    assert saved["settings"] == tuned and saved["rig"] == "sim-test"
    with vision_client(tmp_path) as c:  # the same rig, its own unchanged: restored
        assert c.get("/api/segmentation").json()["settings"] == tuned
    with vision_client(tmp_path, method="triangle") as c:  # the rig config changed since
        seg = c.get("/api/segmentation").json()
        assert seg["settings"] == seg["rig"] and seg["rig"]["method"] == "triangle"
        events = c.get("/api/events").json()
        why = [e["message"] for e in events if e["kind"] == "operator_state_refused"]
        assert any("the rig's own changed" in m for m in why), why


def test_a_pipeline_without_segmentation_says_so(tmp_path: Path) -> None:
    with client_for(tmp_path) as c:  # the oracle test pipeline
        r = c.get("/api/segmentation")
        assert r.status_code == 409 and "no segmentation" in r.json()["detail"]
        assert c.post("/api/lease", json={}, headers=OP).status_code == 200
        assert c.put("/api/segmentation", json={"grid": 8}, headers=OP).status_code == 409
        assert c.get("/api/segmentation/mask").status_code == 409
