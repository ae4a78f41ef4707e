"""From a scenario and a :class:`RunConfig` to the navigator's settings and escape controller,
the same for both drivers (oracle and pipeline), so ``--paper`` means one thing."""

from __future__ import annotations

from backend.loop.controllers import make_escape
from backend.scenarios.registry import ScenarioSpec
from backend.scenarios.types import RunConfig
from planners.escape.types import EscapeController
from planners.navigation.replan import ReplanPolicy
from planners.navigation.types import NavConfig


def nav_config(spec: ScenarioSpec, cfg: RunConfig, base: NavConfig | None = None) -> NavConfig:
    """``base`` (default: the navigator's defaults) with the scenario's arrival radius and the
    run's global/local, veto, replanning, window and budget settings."""
    base = base or NavConfig()
    return NavConfig(
        arrival_radius=spec.arrival_radius,
        use_global=cfg.use_global,
        loop_targets=base.loop_targets,
        handback_frames=base.handback_frames,
        clamp_margin=base.clamp_margin,
        predict_frames=base.predict_frames,
        wall_zones=base.wall_zones,
        safety_filter=cfg.safety_filter,
        plan_window=cfg.nav.plan_window,
        filter_horizon=base.filter_horizon,
        replan=ReplanPolicy(replan_every=cfg.nav.replan_every),
        frame_budget_ms=cfg.nav.frame_budget_ms,
        infeasibility_test=base.infeasibility_test,
    )


def escape_controller(cfg: RunConfig) -> EscapeController | None:
    """The run's escape controller; the DQN without its collision filter when
    ``cfg.nav.rl_filter`` is off (raises :class:`ControllerUnavailable` without weights)."""
    return make_escape(cfg.controller, rl_filter=cfg.nav.rl_filter)
