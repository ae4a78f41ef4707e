"""Escape-controller and planner factories shared by the pipeline and the scenario runner.

``rl`` loads :class:`models.rl_controller.RLEscapeController` lazily (it needs the shipped
weights); :class:`ControllerUnavailable` says why when it cannot be built.
"""

from __future__ import annotations

import importlib

from backend.loop.contract import Controller
from planners.escape.rule import RuleEscapeController
from planners.escape.types import EscapeController
from planners.registry import PlannerOptions, make_planner
from planners.types import Planner

#: Δ frames the rule-based controller holds a temporary target (paper: Δ ∈ ℕ).
RULE_HOLD_FRAMES = 3


class ControllerUnavailable(RuntimeError):
    """The requested escape controller cannot be built here (e.g. no DQN weights)."""


def make_escape(
    controller: Controller | str, rl_filter: bool = True, policy: str | None = None
) -> EscapeController | None:
    """The escape controller for ``none`` / ``rule`` / ``rl`` (None for ``none``); ``rl_filter``
    off gives the paper's unfiltered DQN policy; ``policy`` a weights file (None: shipped)."""
    choice = Controller(controller)
    if choice is Controller.NONE:
        return None
    if choice is Controller.RULE:
        return RuleEscapeController(hold_frames=RULE_HOLD_FRAMES)
    try:
        module = importlib.import_module("models.rl_controller")
        weights = module.SHIPPED if policy is None else policy
        escape: EscapeController = module.RLEscapeController(weights, collision_filter=rl_filter)
    except (ImportError, AttributeError, OSError, ValueError) as exc:
        raise ControllerUnavailable(f"the rl controller is unavailable: {exc}") from exc
    return escape


def make_global_planner(alpha: float, use_global: bool = True) -> Planner | None:
    """AGP with strip factor α, or None in local-only mode."""
    return make_planner("agp", PlannerOptions(alpha=alpha)) if use_global else None
