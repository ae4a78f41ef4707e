"""``parkour bench hardcam``: one table row per perturbation, its command in the header; bad
rows or counts are exit 2."""

from __future__ import annotations

import json

import pytest

from backend.cli.main import main
from benchmarks.hardcam import ROWS
from hardware.sim.perturb import Perturbations


def test_every_row_is_a_valid_perturbation_of_a_known_scenario() -> None:
    from backend.scenarios.registry import SCENARIOS

    for row in ROWS:
        assert row.scenario in SCENARIOS
        assert Perturbations.parse(row.perturb).active == (row.perturb != "")
    assert [r.name for r in ROWS][0] == "clean" and len({r.name for r in ROWS}) == len(ROWS)
    flat = [r for r in ROWS if r.flat_field_px]
    assert [r.name for r in flat] == ["illumination, flat field"]
    plain = next(r for r in ROWS if r.name == "illumination")
    assert (flat[0].scenario, flat[0].perturb) == (plain.scenario, plain.perturb)
    adaptive = [r for r in ROWS if r.threshold]
    assert [(r.name, r.threshold) for r in adaptive] == [("out of focus, adaptive", "adaptive")]


def test_the_table_prints_the_command_and_a_row_per_perturbation(
    capsys: pytest.CaptureFixture[str],
) -> None:
    argv = ["bench", "hardcam", "--seeds", "1", "--max-frames", "3", "--rows", "clean", "latency"]
    assert main(argv) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith(
        "# `parkour bench hardcam --seeds 1 --seed 1000 --rows 'clean' 'latency' --max-frames 3"
    )
    assert lines[3].startswith("| clean | dense-fixed-target | none | 100.0 |")
    assert lines[4].startswith("| latency | dense-fixed-target | latency=2 |")
    flat = ["bench", "hardcam", "--seeds", "1", "--max-frames", "2", "--rows",
            "illumination, flat field"]  # fmt: skip
    assert main(flat) == 0
    line = capsys.readouterr().out.splitlines()[3]
    assert line.startswith("| illumination, flat field | dense-fixed-target | drift=0.3,"
                           "vignette=0.5, `--flat-field 200` |")  # fmt: skip
    assert main([*argv, "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)["rows"]
    assert [r["detection"]["frames"] for r in rows] == [3, 1]  # two frames in the delay line


@pytest.mark.parametrize("argv", [["--rows", "fog"], ["--seeds", "0"], ["--max-frames", "0"]])
def test_bad_arguments_exit_2(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "hardcam", *argv]) == 2
    assert "parkour: error:" in capsys.readouterr().err
