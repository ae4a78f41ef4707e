"""``parkour bench perception-error``: one row per variant (pipeline with each set of fixes,
oracle beside), the command in the header; bad arguments are exit 2."""

from __future__ import annotations

import json

import pytest

from backend.cli.main import main
from benchmarks.perception_error import wilson


def test_wilson_interval_brackets_the_rate() -> None:
    lo, hi = wilson(97, 100)
    assert lo == pytest.approx(0.9154, abs=1e-3) and hi == pytest.approx(0.9897, abs=1e-3)
    assert wilson(0, 10)[0] == 0.0 and wilson(10, 10)[1] == 1.0


def test_a_row_per_variant_and_the_command_in_the_header(
    capsys: pytest.CaptureFixture[str],
) -> None:
    argv = ["bench", "perception-error", "--seeds", "1", "--max-frames", "3",
            "--fixes", "none", "all", "--oracle"]  # fmt: skip
    assert main(argv) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith(
        "# `parkour bench perception-error --scenario dense-fixed-target --seeds 1 --seed 1000 "
        "--controllers rule --fixes none all --oracle --max-frames 3`"
    )
    assert lines[3].startswith("| rule pipeline fixes=none | 1 | 0 | 0 (0–79) | ")
    assert lines[4].startswith("| rule pipeline fixes=manoeuvre,buffer,robot | 1 |")
    assert lines[5].startswith("| rule oracle | 1 |") and "| – |" in lines[5]
    assert main([*argv, "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    frames = [v.get("perception", {}).get("frames") for v in report["variants"]]
    assert frames == [3, 3, None]


@pytest.mark.parametrize(
    "argv", [["--fixes", "fog"], ["--seeds", "0"], ["--max-frames", "0"], ["--scenario", "moon"]]
)
def test_bad_arguments_exit_2(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "perception-error", *argv]) == 2
    assert "parkour: error:" in capsys.readouterr().err
