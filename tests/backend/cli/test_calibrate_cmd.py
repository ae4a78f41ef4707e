"""``parkour calibrate speed`` on the simulated rig (issue #17's done-when): it recovers the
simulator's true slope κ and step-out frequency f_so within 5 %, here on a short sweep across
the step-out (the default sweep's figures, 0.06899 vs 0.06897 and 60.00 vs 60 Hz, come from
the command itself)."""

from __future__ import annotations

import json

import pytest

from backend.cli.main import main
from hardware.sim.robot import PRESETS

SHORT = ["--freqs", "20,40,55,60,65,80,100", "--frames", "10", "--settle", "2"]


@pytest.mark.parametrize("preset", ["characterisation", "flow-40hz"])
def test_calibrate_speed_recovers_the_simulators_truth(
    preset: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["calibrate", "speed", "--preset", preset, *SHORT, "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    truth = PRESETS[preset]
    assert doc["fit"]["kappa"] == pytest.approx(truth.kappa, rel=0.05)
    assert doc["fit"]["step_out_hz"] == pytest.approx(truth.step_out_hz, rel=0.05)
    assert doc["radius_um"] == truth.radius_um
    print(f"{preset}: κ {doc['fit']['kappa']:.5f} (true {truth.kappa:.5f}), "
          f"f_so {doc['fit']['step_out_hz']:.2f} Hz (true {truth.step_out_hz:g})")  # fmt: skip


def test_calibrate_speed_refuses_bad_input_with_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["calibrate", "speed", "--freqs", "10,x"]) == 2
    assert "comma-separated numbers" in capsys.readouterr().err
