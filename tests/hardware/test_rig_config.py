"""Rig configuration: the example TOML for the paper's rig, overrides and validation."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from pydantic import ValidationError

from hardware.cameras import FileCamera
from hardware.magnetics.helmholtz import PAPER_PAIRS
from hardware.rig_config import EXAMPLE, RigConfig, load_rig_config


@pytest.fixture(autouse=True)
def _clean_env(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("PARKOUR_RIG_CONFIG", raising=False)


def test_example_describes_the_paper_rig() -> None:
    cfg = load_rig_config(EXAMPLE)
    assert cfg.camera.kind == "spinnaker"
    assert cfg.serial.port == "auto" and cfg.serial.heartbeat_hz >= 10
    rig = cfg.helmholtz()
    assert [p.name for p in rig.pairs] == ["medium", "large", "small"]
    expected = [PAPER_PAIRS[n].center_mT_per_A for n in ("medium", "large", "small")]
    np.testing.assert_allclose(rig.mT_per_A, expected)
    assert rig.limits.max_field == 10.0
    assert cfg.optics.um_per_px == pytest.approx(3.45 / 4)
    timing = cfg.link_timing()
    assert timing.boot_wait == 2.0 and timing.heartbeat_hz == 20.0


def test_defaults_match_the_example_calibration() -> None:
    assert RigConfig().helmholtz() == load_rig_config(EXAMPLE).helmholtz()
    assert RigConfig().optics == load_rig_config(EXAMPLE).optics


def test_objectives_are_scale_presets(tmp_path: Path) -> None:
    """``[[optics.objectives]]``: name, magnification, µm/px; the paper's camera by default."""
    scales = {o.name: o.um_per_px for o in RigConfig().optics.objectives}
    assert scales == pytest.approx({"4x": 0.8625, "10x": 0.345, "20x": 0.1725, "40x": 0.08625})
    path = tmp_path / "rig.toml"
    path.write_text('[[optics.objectives]]\nname = "5x dry"\nmagnification = 5\num_per_px = 0.7\n')
    (only,) = load_rig_config(path).optics.objectives
    assert (only.name, only.magnification, only.um_per_px) == ("5x dry", 5.0, 0.7)


def test_env_overrides_the_file(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("PARKOUR_RIG_SERIAL__PORT", "/dev/ttyACM7")
    monkeypatch.setenv("PARKOUR_RIG_CONFIG", str(EXAMPLE))
    cfg = load_rig_config()
    assert cfg.serial.port == "/dev/ttyACM7"
    assert cfg.serial.baudrate == 115200  # the rest still comes from the file


def test_measured_calibration_and_axis_mapping(tmp_path: Path) -> None:
    path = tmp_path / "rig.toml"
    path.write_text(
        '[calibration]\naxes = ["-y", "+x", "+z"]\nmT_per_A = [5.0, 3.0, 12.5]\n'
        "[limits]\nmax_current_A = [0.5, 0.6, 0.7]\nmax_field_mT = 4.0\n"
    )
    rig = load_rig_config(path).helmholtz()
    np.testing.assert_allclose(rig.mT_per_A, [5.0, 3.0, 12.5])
    np.testing.assert_allclose(rig.currents_for([1.0, 2.0, 0.0]), [-2.0 / 5.0, 1.0 / 3.0, 0.0])
    assert rig.limits.max_current == (0.5, 0.6, 0.7)


@pytest.mark.parametrize(
    "text",
    [
        "[serial]\nheartbeat_hz = 5\n",
        '[calibration]\naxes = ["+x", "+x", "+z"]\n',
        "[limits]\nmax_field_mT = -1\n",
        "[camera]\nkind = 'webcam'\n",
        "[serial]\nbaud = 9600\n",
        '[[optics.objectives]]\nname = "4x"\nmagnification = 4\num_per_px = 0\n',
        '[[optics.objectives]]\nname = "4x"\nmagnification = 4\num_per_px = 1\n'
        '[[optics.objectives]]\nname = "4x"\nmagnification = 5\num_per_px = 2\n',
    ],
)
def test_invalid_files_are_rejected(tmp_path: Path, text: str) -> None:
    path = tmp_path / "rig.toml"
    path.write_text(text)
    with pytest.raises(ValidationError):
        load_rig_config(path)


def test_missing_file_is_an_error(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError):
        load_rig_config(tmp_path / "nope.toml")


def test_file_camera_from_config(tmp_path: Path) -> None:
    clip = tmp_path / "clip.avi"
    writer = cv2.VideoWriter(str(clip), cv2.VideoWriter.fourcc(*"MJPG"), 10.0, (32, 24))
    for _ in range(2):
        writer.write(np.zeros((24, 32, 3), np.uint8))
    writer.release()
    path = tmp_path / "rig.toml"
    path.write_text(f'[camera]\nkind = "file"\nsource = "{clip}"\npace = "fast"\n')
    cam = load_rig_config(path).open_camera()
    assert isinstance(cam, FileCamera)
    assert cam.read(timeout=2.0).image.shape == (24, 32, 3)
    cam.close()
