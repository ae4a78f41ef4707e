"""Rig building from settings, and the settings themselves."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest

from backend.loop.contract import SpeedModel
from backend.rig import Rig, build_rig, load_factory
from backend.settings import Settings
from tests.backend.fakes import StraightLinePipeline


def test_sim_rig_from_settings_uses_the_named_pipeline(tmp_path: Path) -> None:
    settings = Settings(
        data_dir=tmp_path, pipeline="tests.backend.fakes:build_pipeline", sim_camera_mode="free"
    )
    rig = build_rig(settings)
    try:
        assert rig.frame_size == (2000, 2000) and rig.fps == pytest.approx(25.0)
        assert rig.um_per_px == pytest.approx(5.0 / 25.0) and not rig.monotonic_clock
        assert isinstance(rig.build_pipeline(), StraightLinePipeline)
        assert rig.camera.read(5.0).image.shape == (2000, 2000, 3)
        assert rig.info["scene"] == "dense"
    finally:
        rig.close()
    assert rig.coils.closed  # type: ignore[attr-defined]


def test_the_sim_rig_times_frames_by_world_steps_and_takes_a_fitted_model(tmp_path: Path) -> None:
    """A paced sim camera stamps wall time; the robot moves one world step Δ per frame, so a
    speed calibration times the sim's frames by seq · Δ.  An accepted speed model rolls the
    sim's robot, and None gives it its own back."""
    rig = build_rig(Settings(data_dir=tmp_path, pipeline="tests.backend.fakes:build_pipeline"))
    try:
        frame = rig.camera.read(5.0)
        assert rig.frame_time(replace(frame, seq=50, t_capture=1e6)) == pytest.approx(50 * 0.04)
        assert rig.world is not None
        own = rig.world.robot.params
        rig.apply_speed_model(SpeedModel(0.05, 45.0, 5.0))
        assert (rig.world.robot.params.kappa, rig.world.robot.params.step_out_hz) == (0.05, 45.0)
        rig.apply_speed_model(None)
        assert rig.world.robot.params == own
        real = Rig("real", rig.camera, rig.coils, rig.frame_size, 1.0, 25.0, load_factory(
            "tests.backend.fakes:build_pipeline"), rig.settings)  # fmt: skip
        assert real.frame_time(replace(frame, t_capture=123.5)) == 123.5
        real.apply_speed_model(SpeedModel(0.05, 45.0, 5.0))  # a real robot has its own: no-op
        assert rig.world.robot.params == own
    finally:
        rig.close()


def test_the_sim_rigs_camera_takes_the_hard_camera_perturbations(tmp_path: Path) -> None:
    settings = Settings(data_dir=tmp_path, sim_camera_mode="free", sim_perturb="drop=0.5,noise=8")
    rig = build_rig(settings)
    try:
        assert rig.info["perturb"] == "noise=8,drop=0.5"
        seqs = [rig.camera.read(5.0).seq for _ in range(6)]
        assert seqs == sorted(seqs) and seqs[-1] - seqs[0] > 5  # frames were lost on the way
    finally:
        rig.close()
    with pytest.raises(ValueError, match="unknown perturbation 'fog=1'"):
        build_rig(Settings(data_dir=tmp_path, sim_perturb="fog=1"))


def test_bad_pipeline_specs_and_missing_rig_config(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="module:callable"):
        load_factory("nocolon")
    with pytest.raises(ValueError, match="not found"):
        load_factory("backend.no_such_pipeline:build")
    with pytest.raises(ValueError, match="no callable"):
        load_factory("backend.settings:nothing_here")
    with pytest.raises(FileNotFoundError, match="use --rig sim"):
        build_rig(Settings(rig=str(tmp_path / "missing.toml")))


def test_settings_read_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("PARKOUR_PORT", "9123")
    monkeypatch.setenv("PARKOUR_TOKEN", "abc")
    monkeypatch.setenv("PARKOUR_CORS_ORIGINS", '["http://lab:3000"]')
    s = Settings()
    assert s.port == 9123 and s.token_value == "abc" and s.cors_origins == ["http://lab:3000"]
    assert s.stream_max_width == 1024 and s.host == "127.0.0.1"
    assert "abc" not in repr(s)
