"""End-to-end closed loop in the simulator: arrival, determinism and the --json contract."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from backend.cli.main import main
from backend.loop.contract import Controller
from backend.scenarios import registry as scenarios
from backend.scenarios.episode import run_scenario
from backend.scenarios.types import RunConfig
from backend.vision.annotate import ORANGE
from tests.backend.sim_fixtures import TINY

CONTRACT = (
    "scenario",
    "controller",
    "runs",
    "arrival_rate",
    "collision_free_arrival_rate",
    "median_frames_to_target",
    "compute_ms_p50",
    "compute_ms_p99",
    "per_run",
)


@pytest.fixture
def tiny_registered(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(scenarios.SCENARIOS, "tiny", TINY)


def test_seeded_run_arrives_without_collision() -> None:
    r = run_scenario(TINY, 1, RunConfig(Controller.RULE))
    assert r.reached and r.collision_free and r.collisions == 0
    assert r.frames_to_target is not None and 0 < r.frames_to_target < TINY.max_frames
    assert r.min_clearance > 0.0
    assert r.path_length >= 400.0  # at least the straight distance (≈ 640 px minus γ)
    assert r.distance[0] > r.distance[-1]
    assert set(r.stage_ms) >= {"nav", "plan", "escape"}


def test_same_seed_same_run() -> None:
    a = run_scenario(TINY, 2, RunConfig(Controller.RULE, max_frames=30))
    b = run_scenario(TINY, 2, RunConfig(Controller.RULE, max_frames=30))
    assert a.trajectory == b.trajectory and a.modes == b.modes
    c = run_scenario(TINY, 3, RunConfig(Controller.RULE, max_frames=30))
    assert c.trajectory != a.trajectory


def test_local_only_and_agp_only_run() -> None:
    local = run_scenario(TINY, 1, RunConfig(Controller.RULE, use_global=False, max_frames=25))
    agp = run_scenario(TINY, 1, RunConfig(Controller.NONE, max_frames=25))
    assert local.stage_ms["plan"] == [0.0] * len(local.stage_ms["plan"])
    assert "escape" not in agp.modes
    assert agp.distance[-1] < agp.distance[0] and local.distance[-1] < local.distance[0]


def test_json_contract(
    tiny_registered: None, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    code = main(
        [
            "sim",
            "tiny",
            "--seeds",
            "2",
            "--seed",
            "5",
            "--json",
            "--max-frames",
            "40",
            "--out",
            str(tmp_path),
        ]
    )
    assert code == 0
    summary = json.loads(capsys.readouterr().out)
    assert all(k in summary for k in CONTRACT)
    assert summary["scenario"] == "tiny" and summary["controller"] == "rule"
    assert summary["runs"] == 2 and [r["seed"] for r in summary["per_run"]] == [5, 6]
    runs = summary["per_run"]
    assert summary["arrival_rate"] == sum(r["reached"] for r in runs) / 2
    free = sum(r["reached"] and r["collision_free"] for r in runs) / 2
    assert summary["collision_free_arrival_rate"] == free
    assert [r["collision_free"] for r in runs] == [
        r["collisions"] == r["wall_collisions"] == 0 for r in runs
    ]
    assert summary["compute_ms_max"] == max(r["stage_ms"]["nav"]["max"] for r in runs) > 0
    run = runs[0]
    assert {
        "reached",
        "collisions",
        "collision_frames",
        "frames_to_target",
        "path_length",
        "min_clearance",
        "stage_ms",
    } <= set(run)
    assert (tmp_path / "runs.csv").read_text().count("\n") == 3
    assert json.loads((tmp_path / "summary.json").read_text())["runs"] == 2


def test_unknown_scenario_and_missing_rl_exit_2(
    tiny_registered: None, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["sim", "no-such-scenario"]) == 2
    monkeypatch.setitem(sys.modules, "models.rl_controller", None)  # import fails
    assert main(["sim", "tiny", "--controller", "rl", "--max-frames", "5"]) == 2
    assert "rl controller is unavailable" in capsys.readouterr().err


def test_plot_and_video(tiny_registered: None, tmp_path: Path) -> None:
    png, mp4 = tmp_path / "cmp.png", tmp_path / "run.mp4"
    code = main(["sim", "tiny", "--max-frames", "8", "--plot", str(png), "--video", str(mp4)])
    assert code == 0
    assert png.stat().st_size > 1000 and mp4.stat().st_size > 1000


def test_the_video_seed_and_the_executor_seeds_make_one_ordered_batch(
    tiny_registered: None, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    args = ["sim", "tiny", "--seed", "4", "--seeds", "3", "--max-frames", "6", "--json"]
    assert main(args) == 0
    plain = json.loads(capsys.readouterr().out)
    assert main([*args, "--video", str(tmp_path / "first.mp4")]) == 0
    with_video = json.loads(capsys.readouterr().out)
    assert [r["seed"] for r in with_video["per_run"]] == [4, 5, 6]
    keep = ("seed", "reached", "collisions", "frames")
    for a, b in zip(plain["per_run"], with_video["per_run"], strict=True):
        assert set(keep) <= set(a) and {k: a[k] for k in keep} == {k: b[k] for k in keep}
    assert (tmp_path / "first.mp4").stat().st_size > 1000


def test_workers_and_address_conflict_is_a_usage_error(tiny_registered: None) -> None:
    assert main(["sim", "tiny", "--workers", "1", "--address", "127.0.0.1:1"]) == 2


def _has_orange(frame: np.ndarray) -> bool:
    return bool((np.abs(frame.astype(int) - np.array(ORANGE)).sum(axis=2) < 30).any())


@pytest.mark.parametrize("controller", [Controller.RL, Controller.RULE])
def test_the_video_rings_the_robot_with_the_dqn_s_q_values_while_it_steers(
    controller: Controller,
) -> None:
    frames: list[np.ndarray] = []
    r = run_scenario(TINY, 3, RunConfig(controller), frames.append, render=True)
    steered = r.modes.get("escape", 0) + r.modes.get("hold", 0)
    ringed = sum(_has_orange(f) for f in frames)  # the action taken, in orange
    assert steered > 0 and ringed == (steered if controller is Controller.RL else 0), r.modes


@pytest.mark.parametrize("controller", [Controller.RULE, Controller.NONE])
def test_the_maze_is_solved_through_its_serpentine(controller: Controller) -> None:
    """Fig. S5E with the product's plan window: walls beyond it still close the way (every
    static zone is planned around), and a plan that follows a wall's zones keeps the steering
    chord's clearance from them, so the escape controller never has to push the robot back
    at a bend (a limit cycle before: the robot stood at the first corner for good)."""
    from backend.loop.contract import NavSettings

    nav = NavSettings(frame_budget_ms=None)  # no CPU budget: the same run on any machine
    cfg = RunConfig(controller, True, "oracle", 1500, True, nav)
    assert nav.plan_window == 600.0  # the product's window, smaller than the maze
    r = run_scenario(scenarios.get_scenario("maze"), 1000, cfg)
    assert r.reached and r.collision_free, (r.frames, r.modes)
    assert r.frames_to_target is not None and r.frames_to_target < 900
    assert r.modes.get("escape", 0) <= 5
