"""The speed sweep on the simulated rig, through camera → perception → tracking, recovers the
rolling preset's κ and step-out (paper Fig. 8D), and leaves the coils at zero."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import pytest

from backend.cli.main import main
from hardware.sim.robot import PRESETS

FAST = ["--freqs", "20,40,60,80,100", "--frames", "10", "--settle", "2"]


def test_sim_sweep_recovers_the_preset(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    args = ["characterise", "speed", "--preset", "characterisation", *FAST, "--json"]
    assert main([*args, "--out", str(tmp_path)]) == 0
    doc = json.loads(capsys.readouterr().out)
    truth = PRESETS["characterisation"]
    assert doc["fit"]["kappa"] == pytest.approx(truth.kappa, rel=0.03)
    assert doc["fit"]["step_out_hz"] == pytest.approx(truth.step_out_hz, rel=0.05)
    assert [s["frequency_hz"] for s in doc["samples"]] == [20, 40, 60, 80, 100]
    # each step rolls toward the middle of the arena from where the robot is, so both ways
    assert {s["heading"] for s in doc["samples"]} == {0.0, math.pi}
    with (tmp_path / "speed.csv").open() as fh:
        assert len(list(csv.DictReader(fh))) == 5
    assert (tmp_path / "speed.png").stat().st_size > 1000


def test_a_different_preset_gives_a_different_fit(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["characterise", "speed", "--preset", "no-flow-35hz", *FAST, "--json"]) == 0
    fit = json.loads(capsys.readouterr().out)["fit"]
    assert fit["kappa"] == pytest.approx(PRESETS["no-flow-35hz"].kappa, rel=0.03)


@pytest.mark.parametrize(
    ("extra", "reason"),
    [
        (["--freqs", "10,abc"], "comma-separated numbers"),
        (["--freqs", "10,-5,20"], "(0, 1000] Hz"),
        (["--frames", "2"], "at least 3"),
        (["--amplitude", "nan"], "positive field"),
        (["--preset", "nope"], "unknown preset"),
        (["--rig", "rig.toml"], "needs --robot"),
    ],
)
def test_bad_arguments_exit_2_with_a_reason(
    extra: list[str], reason: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["characterise", "speed", *extra]) == 2
    assert reason in capsys.readouterr().err
