import re

import pytest

from backend.cli.main import main


def test_bench_overlay_prints_each_cost_and_the_simplified_path(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["bench", "overlay", "--frames", "50"]) == 0
    out = capsys.readouterr().out
    head = re.search(r"plan (\d+) vertices, drawn (\d+); message (\d+) B", out)
    assert head is not None, out
    assert 2 <= int(head.group(2)) <= int(head.group(1))  # simplified, ends kept
    for name in ("plan_path", "escape_zone (Case I)", "FrameTelemetry + path", "dump_json"):
        assert re.search(rf"{re.escape(name)}.*: p50 +[\d.]+ µs  p99 +[\d.]+ µs  max", out), name


def test_bench_overlay_rejects_too_few_frames(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "overlay", "--frames", "3"]) == 2
    assert "--frames" in capsys.readouterr().err
