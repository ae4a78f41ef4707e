"""``parkour tune`` end to end on an embedded Ray: Optuna's trials on the training scenes,
the winner against the defaults on held-out seeds, a parameter file ``parkour sim`` reads."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from backend.cli.main import main
from backend.param_file import load_params

from .support import write_spec

#: The single-obstacle scene (Fig. S10A) arrives in ≈ 100 frames.
TUNE = """
name = "tiny-tune"
controller = "rule"
trials = 3
seed = 0
train = { scenarios = ["single-obstacle"], seeds = { first = 0, count = 1 } }
heldout = { scenarios = ["single-obstacle"], seeds = { first = 100, count = 2 } }
[fixed]
max_frames = 220
frame_budget_ms = 0
[space]
alpha = { low = 3.0, high = 9.0 }
replan_every = { choices = [1, 10] }
"""


def test_tune_finds_a_winner_and_plays_it_against_the_defaults_on_held_out_seeds(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    spec = write_spec(tmp_path, TUNE, "tune.toml")
    out = tmp_path / "out"
    assert main(["tune", str(spec), "--workers", "1", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    best = load_params(out / "best.toml").given()
    assert 3.0 <= best["alpha"] <= 9.0 and best["replan_every"] in (1, 10)
    assert best["max_frames"] == 220 and best["frame_budget_ms"] == 0  # the fixed ones kept
    report = (out / "report.md").read_text()
    assert report in printed and "3 trials (OptunaSearch, seed 0)" in report
    assert "seeds 100…101 (2 paired episodes)" in report
    assert f"`alpha={best['alpha']}`" in report
    sim = ["sim", "single-obstacle", "--params", str(out / "best.toml"), "--json", "--seed", "5"]
    assert main(sim) == 0  # parkour sim takes the winner as it is, frame budget included
    assert json.loads(capsys.readouterr().out)["per_run"][0]["frames"] <= 220
