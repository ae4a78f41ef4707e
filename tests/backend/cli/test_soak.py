"""``parkour soak`` end to end on a short run (the figures come from the full command)."""

from __future__ import annotations

import re

import pytest

from backend.cli.main import main

FAKE = "tests.backend.fakes:build_pipeline"


def test_short_soak_loses_no_telemetry(capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["soak", "--frames", "80", "--size", "256", "--warmup", "10", "--pipeline", FAKE])
    out = capsys.readouterr().out
    assert code == 0, out
    frames = int(re.search(r"(\d+) frames in", out).group(1))  # type: ignore[union-attr]
    assert frames >= 80 and f"telemetry rows {frames}, lost 0" in out


def test_soak_rejects_bad_arguments(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["soak", "--frames", "0", "--pipeline", FAKE]) == 2
    assert "--frames" in capsys.readouterr().err
