import math
from pathlib import Path

import pyarrow as pa
import pytest

from backend.batch.executor import Executor, ExecutorConfig
from backend.batch.jobs import (
    HIST_EDGES_MS,
    EpisodeJob,
    histogram,
    pooled_quantile,
    resolved_params,
)
from backend.batch.report import summarise, wilson
from backend.batch.store import episodes_dir, read_table
from backend.batch.sweep import plan_cells, run_sweep
from backend.cli.main import main

from .support import SINGLE, tiny, write_spec


def test_resolved_parameters_are_the_scenarios_and_the_navigators_with_overrides() -> None:
    p = resolved_params(
        EpisodeJob("maze", 1, scenario_params={"alpha": 3.0}, nav_params={"replan_every": 1})
    )
    assert p["alpha"] == 3.0 and p["replan_every"] == 1
    assert p["arrival_radius"] == 10.0 and p["max_frames"] == 2500  # the maze's own settings
    assert p["plan_window"] == 600.0  # the navigator's default


def test_pooled_histogram_quantiles_land_in_the_right_bin() -> None:
    ms = [0.5] * 98 + [20.0, 900.0]
    hist = __import__("numpy").asarray(histogram(ms))
    assert hist.sum() == 100
    p50, p99 = pooled_quantile(hist, 0.5), pooled_quantile(hist, 0.99)
    assert 0.5 <= p50 < 0.5 * 1.13
    assert 20.0 <= p99 < 20.0 * 1.13
    assert pooled_quantile(hist * 0, 0.5) == 0.0
    assert histogram([1e9])[-1] == 1 and len(histogram([])) == len(HIST_EDGES_MS)


def test_the_wilson_interval_holds_the_estimate() -> None:
    for n in range(1, 201):  # 30 of 30 once came out with an upper end below 1
        for k in (0, 1, n // 2, n - 1, n):
            lo, hi = wilson(k, n)
            assert 0.0 <= lo <= k / n <= hi <= 1.0, (k, n)


def test_wilson_interval_known_values() -> None:
    lo, hi = wilson(0, 2)
    assert lo == 0.0 and math.isclose(hi, 0.6576, abs_tol=1e-4)
    lo, hi = wilson(45, 50)
    assert math.isclose(lo, 0.7864, abs_tol=1e-3) and math.isclose(hi, 0.9565, abs_tol=1e-3)


def test_a_rerun_skips_finished_cells_and_runs_only_new_seeds(tmp_path: Path) -> None:
    with Executor(ExecutorConfig(workers=1)) as ex:
        first = run_sweep(tiny(2, SINGLE), tmp_path, ex, progress=False)
        again = run_sweep(tiny(2, SINGLE), tmp_path, ex, progress=False)
        more = run_sweep(tiny(3, SINGLE), tmp_path, ex, progress=False)
    assert (first.cells, first.ran, first.skipped) == (2, 2, 0)
    assert (again.ran, again.skipped) == (0, 2)
    assert (more.cells, more.ran, more.skipped) == (3, 1, 2)
    table = read_table(tmp_path)
    assert table.num_rows == 3 and len(set(table.column("cell_id").to_pylist())) == 3
    assert sorted(table.column("seed").to_pylist()) == [0, 1, 2]
    assert len(list(episodes_dir(tmp_path).glob("part-*.parquet"))) == 2


def test_rows_carry_every_parameter_and_the_report_one_line_per_configuration(
    inproc_tiny: pa.Table,
) -> None:
    rows = inproc_tiny.to_pylist()
    assert {r["alpha"] for r in rows} == {4.0, 8.0}
    assert {r["controller"] for r in rows} == {"rule", "none"}
    assert all(r["max_frames"] == 40 and r["frame_budget_ms"] is None for r in rows)
    assert all(r["frames"] <= 40 and sum(r["nav_ms_hist"]) > 0 for r in rows)
    summaries = summarise(rows)
    assert len(summaries) == 4 and all(s.episodes == 2 for s in summaries)


def test_the_command_runs_writes_the_report_and_resumes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    spec = write_spec(tmp_path, SINGLE.format(count=1))
    out = tmp_path / "out"
    args = ["sweep", str(spec), "--workers", "1", "--out", str(out), "--no-progress"]
    assert main(args) == 0
    assert "1 episodes run, 0 skipped" in capsys.readouterr().out
    report = (out / "report.md").read_text()
    assert report.count("| dense-fixed-target | rule |") == 1
    assert "collision-free arrival [95 % CI]" in report and (out / "arrival.png").stat().st_size
    assert main([*args, "--no-plot"]) == 0
    assert "0 episodes run, 1 skipped" in capsys.readouterr().out


def test_settings_a_controller_ignores_are_one_configuration() -> None:
    """A grid over the DQN's filter plays the rule once per seed (it has no filter), the DQN
    once per filter setting."""
    text = (
        'name = "f"\nscenarios = ["maze"]\ncontrollers = ["rule", "rl"]\n'
        "seeds = {{ first = 0, count = {count} }}\n[grid]\nrl_filter = [true, false]\n"
    )
    spec = tiny(3, text)
    cells = plan_cells(spec)
    by_controller = {
        c: {x.config_id for x in cells if x.job.controller == c} for c in ("rule", "rl")
    }
    assert (len(by_controller["rule"]), len(by_controller["rl"])) == (1, 2)
    assert len(cells) == 3 * 3
