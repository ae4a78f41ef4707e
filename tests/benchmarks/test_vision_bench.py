import json

import pytest

from backend.cli.main import main


def test_bench_vision_prints_figures_for_both_sensor_sizes(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["bench", "vision", "--frames", "2", "--cells", "10", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    sizes = [(r["width"], r["height"]) for r in data["sizes"]]
    assert sizes == [(2448, 2048), (2000, 2000)]
    for r in data["sizes"]:
        assert r["robot"] == "tracking"
        assert r["obstacles"] >= 10  # cells + wall
        assert r["min_ms"] > 0 and r["frames"] == 2


def test_bench_vision_rejects_bad_arguments(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "vision", "--frames", "0"]) == 2
    assert "--frames" in capsys.readouterr().err
