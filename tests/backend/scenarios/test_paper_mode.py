"""``parkour sim --paper`` and the navigator switches: one meaning in both drivers."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from backend.cli.main import build_parser, main
from backend.cli.sim_cmd import nav_settings
from backend.loop.contract import Controller
from backend.loop.controllers import make_global_planner
from backend.scenarios import episode
from backend.scenarios import registry as scenarios
from backend.scenarios.episode import OracleDriver, run_scenario
from backend.scenarios.oracle import OracleObserver
from backend.scenarios.pipeline_mode import PipelineDriver
from backend.scenarios.settings import escape_controller
from backend.scenarios.types import NavSettings, RunConfig
from hardware.sim.world import WorldSnapshot
from models.escape_env import build_observation
from models.rl_controller import RLEscapeController
from planners.types import Plan, Planner, Problem
from tests.backend.sim_fixtures import TINY


def settings_of(*argv: str) -> NavSettings:
    settings: NavSettings = nav_settings(build_parser().parse_args(["sim", "tiny", *argv]))
    return settings


def test_switches_resolve_over_the_product_or_the_paper_defaults() -> None:
    assert settings_of() == NavSettings(10, 600.0, 10.0, True)
    assert settings_of("--paper") == NavSettings(1, None, None, False)
    assert settings_of("--paper", "--replan-every", "3", "--plan-window", "400") == NavSettings(
        3, 400.0, None, False
    )
    assert settings_of("--plan-window", "all", "--budget-ms", "0").plan_window is None
    assert settings_of("--budget-ms", "0").frame_budget_ms is None
    assert settings_of("--budget-ms", "7.5").frame_budget_ms == 7.5


@pytest.mark.parametrize("argv", [["--replan-every", "0"], ["--budget-ms", "-1"]])
def test_bad_switches_exit_2(monkeypatch: pytest.MonkeyPatch, argv: list[str]) -> None:
    monkeypatch.setitem(scenarios.SCENARIOS, "tiny", TINY)
    assert main(["sim", "tiny", "--max-frames", "2", *argv]) == 2


@pytest.mark.parametrize("driver", [OracleDriver, PipelineDriver])
def test_both_drivers_build_the_paper_navigator(driver: type) -> None:
    cfg = RunConfig(Controller.RL, safety_filter=False, nav=NavSettings.paper())
    nav = (
        driver(TINY.build(0), TINY, cfg).navigator
        if driver is OracleDriver
        else (driver(TINY.build(0), TINY, cfg).pipeline.navigator)
    )
    assert nav.config.replan.replan_every == 1 and nav.cache.policy.replan_every == 1
    assert nav.config.plan_window is None and nav.config.frame_budget_ms is None
    assert not nav.config.safety_filter and isinstance(nav.escape, RLEscapeController)
    assert not nav.escape.collision_filter
    product = RunConfig(Controller.RL)
    assert type(escape_controller(product)) is RLEscapeController


def test_greedy_rl_takes_arg_max_q_where_the_filter_refuses() -> None:
    filtered, greedy = RLEscapeController(), RLEscapeController(collision_filter=False)
    cfg = greedy.config
    m = np.array([500.0, 500.0])
    for angle in np.linspace(0.0, 2 * np.pi, 8, endpoint=False):
        # the robot already touches the obstacle: no action clears it one frame ahead
        c = (m + 40.0 * np.array([np.cos(angle), np.sin(angle)]))[None, :]
        radii, vel = np.array([60.0 + cfg.delta]), np.zeros((1, 2))
        q = greedy.policy.q_values(
            build_observation(m, c, radii, vel, cfg.d_max, cfg.v_c_max, cfg.n_nearest)
        )
        assert greedy.choose(m, 10.0, c, radii, vel) == int(np.argmax(q)) != 0
        assert filtered.choose(m, 10.0, c, radii, vel) == 0  # the product holds instead


def test_paper_run_replans_every_frame_and_reports_its_settings(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setitem(scenarios.SCENARIOS, "tiny", TINY)
    assert main(["sim", "tiny", "--paper", "--json", "--max-frames", "20"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["paper"] is True and summary["veto"] is False
    assert summary["navigator"] == {
        "replan_every": 1, "plan_window": None, "frame_budget_ms": None, "rl_filter": False,
        "policy": None,  # the shipped weights
    }  # fmt: skip
    assert {"compute_ms_max", "compute_cpu_ms_max"} <= set(summary)
    observers: list[bool] = []
    monkeypatch.setattr(episode, "OracleObserver", _recording(observers))
    for argv in (["--paper"], []):
        assert main(["sim", "tiny", *argv, "--json", "--max-frames", "2", "--workers", "1"]) == 0
    assert observers == [True, False]  # the paper's zones with --paper only
    capsys.readouterr()
    calls: list[str] = []
    make = make_global_planner  # what episode calls (it imports it from backend.loop.controllers)

    class Counting:
        def __init__(self, inner: Planner) -> None:
            self.inner, self.name = inner, inner.name

        def plan(self, problem: Problem) -> Plan:
            calls.append(running[0])
            return self.inner.plan(problem)

    def counting(alpha: float, use_global: bool = True) -> Counting:
        inner = make(alpha, use_global)
        assert inner is not None  # these runs plan globally
        return Counting(inner)

    monkeypatch.setattr(episode, "make_global_planner", counting)
    running = [""]
    for running[0], nav in (("product", NavSettings()), ("paper", NavSettings.paper())):
        run_scenario(TINY, 1, RunConfig(Controller.RULE, max_frames=20, nav=nav))
    assert calls.count("paper") == 20 > calls.count("product")  # one fresh plan per frame


def _recording(seen: list[bool]) -> type:
    class Recording(OracleObserver):
        def __init__(self, snap: WorldSnapshot, wall_grid: int = 30, *, paper: bool = False):
            seen.append(paper)
            super().__init__(snap, wall_grid, paper=paper)

    return Recording


def test_a_parameter_file_sets_the_run_and_switches_override_it(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    """``--params best.toml`` (what ``parkour tune`` writes) sets the navigator, the scenario's
    α and the veto; an explicit switch still wins."""
    monkeypatch.setitem(scenarios.SCENARIOS, "tiny", TINY)
    best = tmp_path / "best.toml"
    best.write_text(
        '[params]\nalpha = 5.0\nframe_budget_ms = 0.0\nplan_window = "all"\nreplan_every = 1\n'
        "veto = false\nmax_frames = 20\n"
    )
    seen: list[float] = []
    make = make_global_planner

    def spy(alpha: float, use_global: bool = True) -> Planner | None:
        seen.append(alpha)
        return make(alpha, use_global)

    monkeypatch.setattr(episode, "make_global_planner", spy)
    assert main(["sim", "tiny", "--params", str(best), "--replan-every", "4", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["navigator"] == {
        "replan_every": 4, "plan_window": None, "frame_budget_ms": None, "rl_filter": True,
        "policy": None,
    }  # fmt: skip
    assert summary["veto"] is False and seen == [5.0]
    assert summary["runs"] == 1 and summary["mode"] == "oracle"


@pytest.mark.parametrize(
    ("text", "reason"),
    [
        ("alpha = 5.0\n", "one table, [params]"),
        ("[params]\nalpha = -1.0\n", "alpha"),
        ("[params]\nspeed = 3\n", "speed"),
        ("[params\n", "not valid TOML"),
    ],
)
def test_a_bad_parameter_file_exits_2_with_the_reason(
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    tmp_path: Path,
    text: str,
    reason: str,
) -> None:
    monkeypatch.setitem(scenarios.SCENARIOS, "tiny", TINY)
    bad = tmp_path / "bad.toml"
    bad.write_text(text)
    assert main(["sim", "tiny", "--params", str(bad), "--max-frames", "2"]) == 2
    assert reason in capsys.readouterr().err
