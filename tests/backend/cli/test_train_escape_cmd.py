"""``parkour train-escape``'s arguments: what cannot run is a usage error (exit 2) before any
training starts."""

from pathlib import Path

import pytest

from backend.cli.main import main


@pytest.mark.parametrize(
    ("argv", "reason"),
    [
        (["--seeds", "0"], "--seeds must be at least 1"),
        (["--steps", "0"], "--steps must be positive"),
        (["--preset", "paper", "paper"], "--preset names a recipe twice"),
        (["--seeds", "2", "--workers", "1", "--address", "127.0.0.1:1"], "cannot join --address"),
        (["--env", "nav", "--families", "ocean"], "unknown family 'ocean'"),
        (["--families", "straight"], "--families needs --env nav"),
    ],
)
def test_arguments_that_cannot_run_are_usage_errors(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str], reason: str
) -> None:
    assert main(["train-escape", "--out", str(tmp_path / "out"), *argv]) == 2
    assert reason in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
