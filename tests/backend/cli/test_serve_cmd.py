"""``parkour serve`` refuses, in one line, a rig whose devices cannot be opened."""

import re
from pathlib import Path

import pytest

from backend.cli.main import main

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
