import argparse
import json
import math
from pathlib import Path

import numpy as np
import pytest

from benchmarks import scaling
from benchmarks.scenes import FAMILIES, MIN_SPAN, SIZE, generate, scene_set
from planners.geometry import point_clearance, segment_distances


@pytest.mark.parametrize("family", FAMILIES)
@pytest.mark.parametrize("n", [10, 120, 1000])
def test_scenes_are_seeded_free_at_the_ends_and_blocked(family: str, n: int) -> None:
    a, b = generate(family, n, 5).problem, generate(family, n, 5).problem
    np.testing.assert_array_equal(a.centers, b.centers)
    np.testing.assert_array_equal(a.start, b.start)
    assert not np.array_equal(a.centers, generate(family, n, 6).problem.centers)
    assert 0.8 * n <= len(a.radii) <= n
    ends = np.stack([a.start, a.goal])
    assert np.all((ends >= 0.0) & (ends <= SIZE))
    assert point_clearance(ends, a.centers, a.radii).min() > 1.0
    assert np.linalg.norm(a.goal - a.start) >= MIN_SPAN * 0.7  # corridor ends are placed


def test_every_family_blocks_the_straight_line_and_covers_every_direction() -> None:
    scenes = scene_set(200, 100, seed=11)
    assert {s.family for s in scenes} == set(FAMILIES)
    blocked = [
        (
            segment_distances(s.problem.start[None], s.problem.goal[None], s.problem.centers)[0]
            < s.problem.radii
        ).any()
        for s in scenes
    ]
    assert all(blocked)
    d = np.array([s.problem.goal - s.problem.start for s in scenes])
    assert (d[:, 0] == 0).any() and (d[:, 1] == 0).any()
    assert (d[:, 0] < 0).any() and (d[:, 1] < 0).any() and (d[:, 0] > 0).any()


def test_radii_shrink_with_n_like_a_fixed_coverage() -> None:
    r60 = np.median([np.median(generate("uniform", 60, k).problem.radii) for k in range(20)])
    r1000 = np.median([np.median(generate("uniform", 1000, k).problem.radii) for k in range(20)])
    assert 55.0 < r60 < 95.0  # the paper's arenas: 75 px
    assert r60 / r1000 == pytest.approx(math.sqrt(1000 / 60), rel=0.25)


def test_cells_are_grid_cells_and_chains_overlap() -> None:
    cells = generate("cells", 300, 2).problem
    r = float(cells.radii[0])
    g = (r - 25.0) / (0.5 * math.sqrt(2.0))
    np.testing.assert_allclose(cells.radii, r)
    np.testing.assert_allclose(np.mod(cells.centers / g - 0.5 + 1e-9, 1.0), 0.0, atol=1e-6)
    chains = generate("chains", 300, 2).problem
    gap = np.linalg.norm(chains.centers[:, None] - chains.centers[None], axis=2)
    gap -= chains.radii[:, None] + chains.radii[None]
    np.fill_diagonal(gap, np.inf)
    assert np.mean(gap.min(axis=1) < 0.0) > 0.9


def test_unknown_family_and_bad_n() -> None:
    with pytest.raises(ValueError):
        generate("maze", 10, 0)
    with pytest.raises(ValueError):
        generate("uniform", 0, 0)


@pytest.mark.parametrize(("clock", "repeat"), [("wall", 1), ("cpu", 2)])
def test_scaling_bench_reports_every_quantile_and_no_invalid_path(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], clock: str, repeat: int
) -> None:
    parser = argparse.ArgumentParser()
    scaling.add_arguments(parser)
    out = tmp_path / "scaling.png"
    argv = ["--n", "10", "40", "--arenas", "6", "--planners", "agp", "optimal"]
    timing = ["--clock", clock, "--repeat", str(repeat)]
    args = parser.parse_args([*argv, *timing, "--out", str(out)])
    assert scaling.run(args) == 0
    printed = capsys.readouterr().out
    assert (
        f"clock: {clock}" in printed
        and "log-log slope agp" in printed
        and "invalid paths over all scenes and planners: 0" in printed
    )
    summary = json.loads(out.with_suffix(".json").read_text())
    assert (summary["clock"], summary["repeat"]) == (clock, repeat)
    assert out.stat().st_size > 1000 and [r["n"] for r in summary["rows"]] == [10, 40]
    for row in summary["rows"]:
        for stats in row["planners"].values():
            assert stats["p50_ms"] <= stats["p95_ms"] <= stats["p99_ms"] <= stats["max_ms"]
            assert stats["invalid"] == 0 and sum(stats["status"].values()) == 6
        assert row["planners"]["optimal"]["mean_ratio"] == pytest.approx(1.0)
        assert row["planners"]["agp"]["mean_ratio"] >= 1.0 - 1e-9
    assert set(summary["slopes"]) == {"agp", "optimal"}


def test_baseline_imports_a_commits_planners_beside_todays() -> None:
    from benchmarks._baseline import Baseline
    from planners.agp.agp2d import plan_agp

    old = Baseline("HEAD")
    problem = generate("uniform", 60, 3).problem
    plan = old.plan("agp", problem)
    assert type(old.planner("agp")).__module__.startswith("planners_HEAD.")
    assert old.has("agp") and not old.has("agp-never-registered")
    assert plan.length == pytest.approx(plan_agp(problem).length)
