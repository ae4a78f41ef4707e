"""``parkour serve --params FILE`` (``Settings.params_file``): the served loop starts with a
parameter file's settings (``parkour tune``'s ``best.toml``), over the operator's saved ones,
and its navigator runs with the file's replanning, window, budget, veto and RL filter."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from fastapi.testclient import TestClient

from backend.loop.pipeline import VisionPipeline, build_pipeline
from backend.service import create_app
from backend.settings import Settings
from tests.backend.fakes import make_rig
from tests.backend.service.support import OP, service

BEST = """[params]
alpha = 5.04
arrival_radius = 14.0
replan_every = 1
plan_window = "all"
frame_budget_ms = 0
veto = false
rl_filter = false
mode = "oracle"
"""


@contextmanager
def client_for(tmp: Path, **overrides: Any) -> Iterator[TestClient]:
    """The app on the small test world with the product's pipeline (perception, navigator)."""
    settings = Settings(data_dir=tmp, frontend_dir=tmp / "frontend", **overrides)
    rig = make_rig(settings)
    rig.pipeline_factory = build_pipeline
    with TestClient(create_app(settings, rig)) as client:
        yield client


def pipeline(c: TestClient) -> VisionPipeline:
    pipe = service(c).runner.pipeline
    assert isinstance(pipe, VisionPipeline)
    return pipe


def test_the_served_loop_starts_with_the_files_settings(tmp_path: Path) -> None:
    best = tmp_path / "best.toml"
    best.write_text(BEST)
    with client_for(tmp_path, params_file=best) as c:
        params = c.get("/api/params").json()
        assert (params["alpha"], params["arrival_radius"]) == (5.04, 14.0)
        cfg = pipeline(c).navigator.config
        assert cfg.replan.replan_every == 1 and cfg.plan_window is None
        assert cfg.frame_budget_ms is None and not cfg.safety_filter
        assert cfg.arrival_radius == 14.0
        assert not pipeline(c).nav.rl_filter
    with client_for(tmp_path) as c:  # without the file: the product's defaults
        cfg = pipeline(c).navigator.config
        assert cfg.replan.replan_every == 10 and cfg.plan_window == 600.0
        assert cfg.frame_budget_ms == 10.0 and cfg.safety_filter


def test_the_file_wins_over_the_saved_parameters_and_the_rest_are_kept(tmp_path: Path) -> None:
    with client_for(tmp_path) as c:
        assert c.post("/api/lease", json={}, headers=OP).status_code == 200
        saved = {"alpha": 9.0, "arrival_radius": 30.0, "frequency": 20.0}
        assert c.put("/api/params", json=saved, headers=OP).status_code == 200
    best = tmp_path / "best.toml"
    best.write_text("[params]\nalpha = 4.5\n")
    with client_for(tmp_path, params_file=best) as c:
        params = c.get("/api/params").json()
        assert (params["alpha"], params["arrival_radius"], params["frequency"]) == (4.5, 30.0, 20.0)
        assert pipeline(c).navigator.config.arrival_radius == 30.0
