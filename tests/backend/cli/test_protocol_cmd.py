"""``parkour protocol check|run``: the example file validates, a bad file is exit 2 with
the field named, and a small protocol runs headless on the sim with its report written."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from backend.cli.main import main
from backend.settings import REPO_ROOT

EXAMPLE = REPO_ROOT / "docs" / "examples" / "protocol.toml"
#: The oracle test pipeline on the sim's dense scene: fast and deterministic.
FAKE = "tests.backend.fakes:build_pipeline"


def test_the_example_protocol_checks(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["protocol", "check", str(EXAMPLE)]) == 0
    out = capsys.readouterr().out
    assert "ok: dense field: rule vs AGP only: 3 trials, 15 repeats" in out
    assert "trial 1 AGP only: 5 × 2 targets, limit 120 s, on failure skip" in out


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ('name = "x"\n[[trials]]\ntargets = [[1, 1]]\nrepeats = 0\n',
         "trials.0.repeats: Input should be greater than or equal to 1"),
        ('name = "x"\n[[trials]]\ntargets = [[1, 1]]\nrepaets = 2\n',
         "trials.0.repaets: Extra inputs are not permitted"),
        ('name = "x"\n[[trials]]\ntargets = [[3000, 1]]\n',
         "trials[0].targets[0]: (3000, 1) is outside the 2000×2000 px frame"),
        ('name = "x"\ntrials = [', "not valid toml"),
    ],
)  # fmt: skip
def test_a_bad_file_is_exit_2_naming_the_field(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str, message: str
) -> None:
    path = tmp_path / "p.toml"
    path.write_text(text)
    assert main(["protocol", "check", str(path)]) == 2
    assert message in capsys.readouterr().err


def test_run_refuses_a_flow_on_the_sim(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "p.toml"
    path.write_text('name = "x"\n[[trials]]\ntargets = [[1, 1]]\nflow_ul_min = 3\n')
    assert main(["protocol", "check", str(path)]) == 0  # a real rig may have a pump
    assert main(["protocol", "run", str(path)]) == 2
    assert "flow_ul_min is set, but the simulated rig has no pump" in capsys.readouterr().err


def test_check_takes_the_rigs_frame(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["protocol", "check", str(EXAMPLE), "--frame", "640,480"]) == 2
    assert "outside the 640×480 px frame" in capsys.readouterr().err
    assert main(["protocol", "check", str(EXAMPLE), "--frame", "big"]) == 2


def test_run_prints_each_attempt_and_the_summary_and_writes_the_report(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "p.json"
    path.write_text(
        '{"name": "two", "trials": [{"robot": {"rule": "nearest", "at": [60, 60]},'
        ' "targets": [[160, 60], [60, 60]], "repeats": 2},'
        ' {"targets": [[1900, 1900]], "stop": {"time_limit_s": 0.5}}]}'
    )
    out_dir = tmp_path / "out"
    code = main(["protocol", "run", str(path), "--pipeline", FAKE, "--out", str(out_dir)])
    out = capsys.readouterr().out
    assert code == 0, out  # completed, though its last repeat failed
    assert "trial 0 repeat 1 attempt 0: success" in out
    assert "trial 1 repeat 0 attempt 0: timeout" in out
    assert "all: 2/3 = 67% (95 % CI 0.21-0.94)" in out
    text = (out_dir / "protocol-000001_report.csv").read_text()
    rows = list(csv.DictReader(text.splitlines()))
    assert [r["outcome"] for r in rows] == ["success", "success", "timeout"]
    for name in ("report.parquet", "figure.svg", "figure.pdf"):
        assert (out_dir / f"protocol-000001_{name}").stat().st_size > 100


@pytest.mark.parametrize("name", ["speed", "flow"])
def test_the_example_characterisations_check(name: str, capsys: pytest.CaptureFixture[str]) -> None:
    path = REPO_ROOT / "docs" / "examples" / f"{name}.toml"
    assert main(["protocol", "check", str(path), "--scene", "channel"]) == 0
    assert f"ok: {'speed vs frequency' if name == 'speed' else 'velocity vs flow'}" in (
        capsys.readouterr().out
    )


def test_a_flow_characterisation_needs_the_channel(
    capsys: pytest.CaptureFixture[str],
) -> None:
    path = REPO_ROOT / "docs" / "examples" / "flow.toml"
    assert main(["protocol", "run", str(path)]) == 2  # the dense scene has no pump
    assert "needs a pump: run it with --scene channel" in capsys.readouterr().err


def test_run_a_speed_characterisation_on_the_channel(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "speed.toml"
    path.write_text(
        'kind = "speed"\nname = "quick"\nrobot = { rule = "nearest", at = [560, 200] }\n'
        "frequencies_hz = [20, 40, 60, 80, 100]\nframes = 10\nsettle_frames = 2\n"
    )
    out_dir = tmp_path / "out"
    args = ["protocol", "run", str(path), "--scene", "channel", "--pipeline", FAKE]
    code = main([*args, "--out", str(out_dir)])
    out = capsys.readouterr().out
    assert code == 0, out
    assert "step 5 of 5: success" in out and "completed (all 5 steps ran; fitted: κ" in out
    assert "f_so = 60 ±" in out  # the channel's robot steps out at 60 Hz (oracle tracking)
    rows = list(csv.DictReader((out_dir / "protocol-000001_report.csv").read_text().splitlines()))
    assert [float(r["frequency_hz"]) for r in rows] == [20, 40, 60, 80, 100]
    for name in ("report.parquet", "figure.svg", "figure.pdf"):
        assert (out_dir / f"protocol-000001_{name}").stat().st_size > 100
