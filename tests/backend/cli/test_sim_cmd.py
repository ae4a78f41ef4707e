"""``parkour sim --perturb``: the hard-camera suite's text form is parsed into the run, reported
in the summary with the detection figures, and bad text or a mode without frames is exit 2."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from backend.cli.main import build_parser, main
from backend.scenarios import registry as scenarios
from hardware.sim.perturb import Perturbations
from models.policy import SHIPPED
from tests.backend.sim_fixtures import TINY


@pytest.fixture
def tiny_registered(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(scenarios.SCENARIOS, "tiny", TINY)


def test_the_option_parses_into_typed_perturbations() -> None:
    args = build_parser().parse_args(["sim", "tiny", "--perturb", "defocus=2.5,latency=2"])
    assert args.perturb == Perturbations(defocus=2.5, latency=2)
    assert build_parser().parse_args(["sim", "tiny"]).perturb is None


@pytest.mark.parametrize(
    ("text", "reason"),
    [
        ("latency=5", "latency must be in [0, 3]"),
        ("blur=3", "unknown perturbation 'blur=3'"),
        ("noise=x", "noise needs a number"),
    ],
)
def test_bad_values_exit_2_with_the_reason(
    text: str, reason: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["sim", "tiny", "--mode", "pipeline", "--perturb", text])
    assert exc.value.code == 2
    assert reason in capsys.readouterr().err


def test_perturbations_need_the_pipeline_mode(
    tiny_registered: None, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["sim", "tiny", "--perturb", "noise=8", "--max-frames", "3"]) == 2
    assert "--perturb needs --mode pipeline" in capsys.readouterr().err
    argv = ["sim", "tiny", "--mode", "pipeline", "--perturb", "touching=3", "--max-frames", "3"]
    assert main(argv) == 2  # the tiny scene has 4 moving cells
    assert "touching=3: tiny has 4 moving cells, too few for 3 pairs" in capsys.readouterr().err


def test_a_flat_field_needs_the_pipeline_a_positive_size_and_is_reported(
    tiny_registered: None, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["sim", "tiny", "--flat-field", "200", "--max-frames", "3"]) == 2
    assert "--flat-field needs --mode pipeline" in capsys.readouterr().err
    for bad in ("0", "-5", "inf", "wide"):
        with pytest.raises(SystemExit) as exc:
            main(["sim", "tiny", "--mode", "pipeline", "--flat-field", bad])
        assert exc.value.code == 2
        assert "--flat-field" in capsys.readouterr().err
    argv = ["sim", "tiny", "--mode", "pipeline", "--max-frames", "4", "--json"]
    assert main([*argv, "--flat-field", "200", "--threshold", "adaptive"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert (summary["flat_field_px"], summary["threshold"]) == (200.0, "adaptive")
    assert main(argv) == 0
    summary = json.loads(capsys.readouterr().out)
    assert "flat_field_px" not in summary and "threshold" not in summary
    assert main(["sim", "tiny", "--threshold", "adaptive", "--max-frames", "3"]) == 2
    assert "--threshold needs --mode pipeline" in capsys.readouterr().err


def test_a_perturbed_pipeline_run_reports_its_perturbations_and_detection(
    tiny_registered: None, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["sim", "tiny", "--mode", "pipeline", "--max-frames", "8", "--json",
            "--perturb", "noise=8,latency=1"]  # fmt: skip
    assert main(argv) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["perturb"] == "noise=8,latency=1"
    detection = summary["detection"]
    assert detection["frames"] == 7  # the first frame is still in the delay line
    assert detection["robot_found_rate"] == 1.0 and detection["obstacle_recall"] > 0.8
    assert summary["per_run"][0]["detection"]["frames"] == 7
    assert main(["sim", "tiny", "--mode", "pipeline", "--max-frames", "4"]) == 0
    plain = capsys.readouterr().out
    assert "perturb" in plain and "detection robot_found_rate" in plain


def test_a_policy_file_drives_the_rl_controller(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``--policy`` names the DQN's weights (``parkour train-escape``'s best.npz): a copy of the
    shipped ones plays the shipped game, weights that always hold hold, a missing file is
    exit 2."""
    argv = ["sim", "single-obstacle", "--seed", "1", "--controller", "rl", "--json"]

    def played(*extra: str) -> dict[str, object]:
        assert main([*argv, *extra]) == 0
        run = json.loads(capsys.readouterr().out)["per_run"][0]
        return {k: run[k] for k in ("frames", "modes", "path_length", "reached")}

    shipped = played()
    assert shipped["modes"]["escape"] > 0  # type: ignore[index]  # the DQN steered
    with np.load(SHIPPED, allow_pickle=False) as weights:
        arrays = dict(weights)
    np.savez(tmp_path / "copy.npz", **arrays)
    assert played("--policy", str(tmp_path / "copy.npz")) == shipped
    arrays["b2"] = arrays["b2"] + np.eye(9, dtype=np.float32)[0] * 1e4  # Q(hold) above all
    np.savez(tmp_path / "hold.npz", **arrays)
    held = played("--policy", str(tmp_path / "hold.npz"), "--no-veto")
    holds = held["modes"].get("hold", 0)  # type: ignore[attr-defined]
    assert holds > shipped["modes"].get("hold", 0)  # type: ignore[attr-defined]
    assert main([*argv, "--policy", str(tmp_path / "gone.npz")]) == 2
    assert "--policy" in capsys.readouterr().err
