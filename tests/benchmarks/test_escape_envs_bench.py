"""``parkour bench escape-envs`` prints both envs' rates per round and the ratio, and refuses
a non-positive count."""

from __future__ import annotations

import re

import pytest

from backend.cli.main import main


def test_it_prints_both_envs_and_the_ratio(capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["bench", "escape-envs", "--paper-steps", "50", "--nav-steps", "5", "--rounds", "2"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert len(re.findall(r"^  Escape-v0 .* per CPU-s", out, re.M)) == 2
    assert len(re.findall(r"^  NavEscape-v0 .* per CPU-s .* successful$", out, re.M)) == 2
    ratios = [float(x) for x in re.findall(r"costs ([\d.]+)× Escape-v0's CPU", out)]
    assert len(ratios) == 2 and all(r > 0 for r in ratios)
    low, high = min(ratios), max(ratios)
    assert f"ratio over 2 rounds: {low:.1f}–{high:.1f}×" in out
    assert main([*argv[:2], "--rounds", "0"]) == 2
