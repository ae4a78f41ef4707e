import tomllib
from pathlib import Path

import pytest

from backend.batch.jobs import nav_params
from backend.batch.spec import PARAM_NAMES, SweepSpec, load_sweep
from backend.batch.sweep import make_job, plan_cells
from backend.batch.tune import load_tune
from backend.cli.main import main

from .support import tiny, write_spec

GOOD = """
name = "ok"
scenarios = ["dense-fixed-target", "moving-target"]
controllers = ["rule"]
seeds = [3, 5]
[grid]
alpha = [4.0, 6.0]
replan_every = [1, 10, 20]
[random]
draws = 4
seed = 7
params.arrival_radius = { low = 10.0, high = 30.0 }
params.plan_window = { choices = [300.0, "all"] }
"""


def spec(text: str) -> SweepSpec:
    return SweepSpec.model_validate(tomllib.loads(text))


def test_every_navigator_setting_is_a_sweep_parameter() -> None:
    # A field added to NavSettings must be given a validated parameter here as well.
    assert set(nav_params()) <= set(PARAM_NAMES)


def test_grid_times_draws_times_scenarios_times_seeds() -> None:
    s = spec(GOOD)
    assert len(s.points()) == 2 * 3 * 4
    cells = plan_cells(s)
    assert len(cells) == 2 * 1 * 24 * 2
    assert len({c.config_id for c in cells}) == 2 * 24
    assert {c.job.seed for c in cells} == {3, 5}


def test_random_draws_are_reproducible_and_in_range() -> None:
    a, b = spec(GOOD).points(), spec(GOOD).points()
    assert a == b
    assert all(10.0 <= p["arrival_radius"] <= 30.0 for p in a)
    assert {p["plan_window"] for p in a} <= {300.0, "all"}
    other = spec(GOOD.replace("seed = 7", "seed = 8")).points()
    assert [p["arrival_radius"] for p in other] != [p["arrival_radius"] for p in a]


def test_a_job_maps_the_spec_spellings_to_the_navigator() -> None:
    job = make_job(
        "maze",
        "rl",
        {
            "plan_window": "all",
            "frame_budget_ms": 0,
            "alpha": 3.0,
            "veto": False,
            "replan_every": 2,
        },
        seed=9,
    )
    assert job.nav_params == {"plan_window": None, "frame_budget_ms": None, "replan_every": 2}
    assert job.scenario_params == {"alpha": 3.0}
    assert (job.veto, job.controller, job.seed) == (False, "rl", 9)


def test_config_ids_depend_on_parameters_not_on_the_sweep() -> None:
    a = {c.config_id for c in plan_cells(tiny(2))}
    b = {c.config_id for c in plan_cells(tiny(5))}
    assert len(a) == 4 and a == b


BAD = [
    (
        "name = 'x'\nscenarios = ['nowhere']\nseeds = [0]\n",
        "scenarios: unknown scenario 'nowhere'",
    ),
    (
        "name = 'x'\nscenarios = ['maze']\nseeds = [0]\n[grid]\nalpah = [1.0]\n",
        "grid: unknown parameter 'alpah'",
    ),
    (
        "name = 'x'\nscenarios = ['maze']\nseeds = [0]\n[grid]\nalpha = [-1.0]\n",
        "grid: alpha = -1.0: Input should be greater than or equal to 1",
    ),
    ("name = 'x'\nscenarios = ['maze']\nseeds = { count = 0 }\n", "seeds"),
    ("name = 'x'\nscenarios = ['maze']\nseeds = [0]\ncontrollers = ['pid']\n", "controllers.0"),
    (
        "name = 'x'\nscenarios = ['maze']\nseeds = [0]\n"
        "[fixed]\nalpha = 2.0\n[grid]\nalpha = [1.0]\n",
        "alpha is both fixed and swept",
    ),
    (
        "name = 'x'\nscenarios = ['maze']\nseeds = [0]\n[random]\ndraws = 2\n"
        "params.veto = { low = 0.0, high = 1.0 }\n",
        "veto takes choices",
    ),
    ("name = 'x'\nscenarios = ['maze']\nseeds = [0]\nsceanrios = 1\n", "sceanrios: Extra inputs"),
    ("name = 'x'\nscenarios = [maze\n", "not valid TOML"),
]


@pytest.mark.parametrize(("text", "message"), BAD)
def test_a_bad_spec_exits_2_with_one_clear_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str, message: str
) -> None:
    path = write_spec(tmp_path, text)
    assert main(["sweep", str(path), "--workers", "1", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert err.startswith(f"parkour: error: {path}: ")
    assert message in err
    assert not (tmp_path / "o").exists()


def test_a_missing_spec_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["sweep", str(tmp_path / "none.toml"), "--workers", "1"]) == 2
    assert "no such file" in capsys.readouterr().err


def test_workers_1_cannot_join_a_cluster(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = write_spec(tmp_path, GOOD)
    assert main(["sweep", str(path), "--workers", "1", "--address", "127.0.0.1:1"]) == 2
    assert "in-process" in capsys.readouterr().err


def test_dry_run_counts_the_cells(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = write_spec(tmp_path, GOOD)
    assert main(["sweep", str(path), "--dry-run", "--out", str(tmp_path / "o")]) == 0
    assert "48 configurations × 2 seeds = 96 cells" in capsys.readouterr().out


def test_a_bad_tune_spec_exits_2_before_ray_starts(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    text = (
        "name = 't'\ntrials = 4\n"
        "train = { scenarios = ['maze'], seeds = { count = 2 } }\n"
        "heldout = { scenarios = ['maze'], seeds = { first = 9, count = 2 } }\n"
        "[space]\nalpha = { low = 5.0, high = 1.0 }\n"
    )
    path = write_spec(tmp_path, text)
    assert main(["tune", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "space.alpha" in err and "must be below high" in err


STUDIES = sorted((Path(__file__).parents[3] / "benchmarks" / "studies").glob("*.toml"))


@pytest.mark.parametrize("path", STUDIES, ids=lambda p: p.name)
def test_the_shipped_studies_load(path: Path) -> None:
    if path.name.startswith("tune-"):
        assert load_tune(path).name
    else:
        spec = load_sweep(path)
        assert spec.scenarios and spec.controllers
    assert len(STUDIES) >= 3  # the two of issue 19 and the families of issue 18
