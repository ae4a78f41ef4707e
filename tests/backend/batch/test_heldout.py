"""A sweep's ``[heldout]`` table: its best configuration (pooled collision-free arrival, ties
by time to target) against the defaults on seeds the sweep never ran, paired (McNemar), in
the report, ``heldout.json`` and a parameter file ``parkour sim`` and ``serve`` read."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from backend.batch.heldout import best_point, read_heldout
from backend.batch.sweep import plan_cells
from backend.cli.main import main
from backend.param_file import load_params

from .support import tiny, write_spec

#: The single-obstacle scene (Fig. S10A) arrives in ≈ 100 frames, so outcomes differ by α.
HELD = """
name = "held"
scenarios = ["single-obstacle"]
controllers = ["rule"]
seeds = {{ first = 0, count = {count} }}
[fixed]
max_frames = 220
frame_budget_ms = 0
[grid]
alpha = [3.0, 9.0]
[heldout]
seeds = {{ first = 100, count = 2 }}
"""


def rows_for(text: str, outcome: dict[float, list[tuple[bool, bool, int | None]]]) -> list[Any]:
    """Episode rows of the sweep ``text`` (two seeds): (reached, collision-free, frames) per
    seed, by the configuration's α."""
    spec = tiny(2, text)
    rows = []
    for cell in plan_cells(spec):
        alpha = cell.job.scenario_params["alpha"]
        reached, free, frames = outcome[alpha][cell.job.seed]
        rows.append({"config_id": cell.config_id, "reached": reached, "collision_free": free,
                     "frames_to_target": frames})  # fmt: skip
    return rows


def test_the_best_configuration_arrives_most_often_and_then_soonest() -> None:
    spec = tiny(2, HELD)
    arrives_once = rows_for(HELD, {3.0: [(True, True, 90), (True, False, 80)],
                                   9.0: [(True, True, 99), (True, True, 120)]})  # fmt: skip
    assert best_point(spec, arrives_once, "rule")["alpha"] == 9.0
    sooner = rows_for(HELD, {3.0: [(True, True, 90), (True, True, 80)],
                             9.0: [(True, True, 99), (True, True, 120)]})  # fmt: skip
    assert best_point(spec, sooner, "rule")["alpha"] == 3.0
    with pytest.raises(ValueError, match="no episode of controller rl"):
        best_point(spec, sooner, "rl")


def test_a_sweep_with_heldout_seeds_reports_its_best_against_the_defaults(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    spec = write_spec(tmp_path, HELD.format(count=2))
    out = tmp_path / "out"
    args = ["sweep", str(spec), "--workers", "1", "--out", str(out), "--no-progress", "--no-plot"]
    assert main(args) == 0
    held = read_heldout(out)
    assert held is not None and set(held) == {"rule"}
    h = held["rule"]
    assert h.episodes == 2 and h.only_chosen + h.only_default <= 2 and 0.0 <= h.p_value <= 1.0
    assert h.chosen["alpha"] in (3.0, 9.0) and "alpha" not in h.defaults
    assert h.defaults == {"max_frames": 220, "frame_budget_ms": 0}
    best = load_params(out / "best-rule.toml")
    assert best.given() == h.chosen
    report = (out / "report.md").read_text()
    assert "## Held out: the best configuration of `rule` against the defaults" in report
    assert f"Best (collision-free arrival pooled over the sweep's families, ties: time to " \
           f"target): `alpha={h.chosen['alpha']}`" in report  # fmt: skip
    assert "seeds 100…101 (2 paired episodes)" in report
    capsys.readouterr()
    assert main([*args, "--report-only"]) == 0  # the report keeps it without running again
    assert "Held out" in (out / "report.md").read_text()
    assert main(args) == 0  # a finished sweep rerun: nothing new, held-out results kept
    assert "held out, rule: unchanged since the last run" in capsys.readouterr().err
    assert read_heldout(out) == held
    more = write_spec(tmp_path, HELD.format(count=2).replace("100, count = 2", "100, count = 3"))
    assert main(["sweep", str(more), *args[2:]]) == 0  # other held-out seeds: played again
    again = read_heldout(out)
    assert again is not None and again["rule"].episodes == 3


def test_heldout_seeds_may_not_overlap_the_sweeps(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    text = HELD.format(count=2).replace("first = 100", "first = 1")
    spec = write_spec(tmp_path, text)
    assert main(["sweep", str(spec), "--workers", "1", "--dry-run"]) == 2
    assert "heldout.seeds overlap the sweep's seeds (seed 1)" in capsys.readouterr().err
