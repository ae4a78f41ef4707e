"""``parkour serve`` refuses, in one line, a rig whose devices cannot be opened and a bad
parameter file, and names what it takes from a good one."""

import re
from pathlib import Path

import pytest

from backend.cli.main import main
from backend.cli.serve_cmd import params_line

EXAMPLE = Path(__file__).resolve().parents[3] / "hardware" / "rig.example.toml"


def test_missing_camera_is_one_clear_line_and_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    text = EXAMPLE.read_text()
    text = re.sub(r'(?m)^kind = "spinnaker".*$', 'kind = "file"', text, count=1)
    clip = tmp_path / "no-such-clip.avi"
    text = re.sub(r'(?m)^source = "".*$', f'source = "{clip}"', text, count=1)
    config = tmp_path / "rig.toml"
    config.write_text(text)
    assert main(["serve", "--rig", str(config), "--data-dir", str(tmp_path / "data")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("parkour: error: cannot open the rig") and err.count("\n") == 1
    assert "no-such-clip.avi" in err


def test_a_bad_parameter_file_is_one_clear_line_and_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    best = tmp_path / "best.toml"
    best.write_text("[params]\nalpha = 0\n")
    data = str(tmp_path / "data")
    assert main(["serve", "--params", str(best), "--data-dir", data]) == 2
    err = capsys.readouterr().err
    assert err == f"parkour: error: {best}: alpha: Input should be greater than or equal to 1\n"
    assert main(["serve", "--params", str(tmp_path / "none.toml"), "--data-dir", data]) == 2
    assert "none.toml: no such file" in capsys.readouterr().err


def test_the_served_settings_of_a_file_are_named_and_the_simulation_ones_set_aside(
    tmp_path: Path,
) -> None:
    best = tmp_path / "best.toml"
    best.write_text('[params]\nalpha = 5.0\nplan_window = "all"\nmode = "oracle"\nwall_grid = 20\n')
    assert params_line(best) == (
        f"parameters from {best}: alpha = 5.0, plan_window = all "
        "(not used by serve: mode, wall_grid)"
    )
