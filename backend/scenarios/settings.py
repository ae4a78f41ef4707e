"""From a scenario and a :class:`RunConfig` to the navigator's settings and escape controller,
the same for both drivers (oracle and pipeline), so ``--paper`` means one thing."""

from __future__ import annotations

from backend.loop.controllers import make_escape
from backend.scenarios.registry import ScenarioSpec
from backend.scenarios.types import RunConfig
from planners.escape.types import EscapeController
from planners.navigation.types import NavConfig


def nav_config(spec: ScenarioSpec, cfg: RunConfig) -> NavConfig:
    """The navigator's settings for a run of ``spec``: its arrival radius, the run's
    global/local and veto switches, and the run's :class:`NavSettings`."""
    return cfg.nav.nav_config(
        arrival_radius=spec.arrival_radius,
        use_global=cfg.use_global,
        loop_targets=False,
        safety_filter=cfg.safety_filter,
    )


def escape_controller(cfg: RunConfig) -> EscapeController | None:
    """The run's escape controller; the DQN without its collision filter when
    ``cfg.nav.rl_filter`` is off, with ``cfg.nav.policy``'s weights (raises
    :class:`ControllerUnavailable` without them)."""
    return make_escape(cfg.controller, cfg.nav.rl_filter, cfg.nav.policy)
