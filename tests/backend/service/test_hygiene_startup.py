"""``parkour serve`` refuses a blank token and an unwritable data dir in one line (exit 2)."""

from __future__ import annotations

from pathlib import Path

import pytest

from backend.cli.main import main


def test_a_whitespace_token_is_refused_at_startup(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setenv("PARKOUR_TOKEN", "   ")
    assert main(["serve", "--data-dir", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "token" in err and "blank" in err, err


def test_an_unwritable_data_dir_is_one_line_and_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("not a directory")
    assert main(["serve", "--data-dir", str(blocker / "data")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "not writable" in err and "Traceback" not in err, err
