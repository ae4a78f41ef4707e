"""Scenario registry for ``parkour sim``: the paper's simulations on top of
:mod:`hardware.sim.scenes` (Fig. 4A/E/F, Figs. S3 and S8).

Each :class:`ScenarioSpec` builds a seeded :class:`hardware.sim.scenes.Scene` and carries the
navigation settings of that figure (AGP α, arrival radius γ [px], wall grid g [px], frame
budget).  Local-only versus with-AGP is not a scenario but ``--no-global`` on any of them.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from hardware.sim.scenes import Scene, dense_field, open_field, vascular_phantom


@dataclass(frozen=True, slots=True)
class ScenarioSpec:
    """One named scenario.  ``build(seed)`` returns a fresh seeded scene."""

    name: str
    help: str
    build: Callable[[int], Scene]
    max_frames: int = 1500
    alpha: float = 6.0
    arrival_radius: float = 20.0
    wall_grid: int = 30


def _static_field(seed: int) -> Scene:
    return open_field(seed, name="static-field", n_dynamic=0, n_static=55)


def _random_motion(seed: int) -> Scene:
    return open_field(seed, name="random-motion", n_dynamic=30, n_static=5, speed_range=(2, 5))


def _common_direction(seed: int) -> Scene:
    # every obstacle drifts downwards, across the start→target diagonal
    return open_field(seed, name="common-direction", common_heading=math.pi / 2)


SCENARIOS: dict[str, ScenarioSpec] = {
    s.name: s
    for s in (
        ScenarioSpec("static-field", "55 static obstacles, online replanning (Fig. S3)",
                     _static_field),
        ScenarioSpec("random-motion", "30 randomly moving + 5 static obstacles, 2-5 px/frame",
                     _random_motion),
        ScenarioSpec("common-direction", "50 obstacles drifting in one direction + 5 static",
                     _common_direction),
        ScenarioSpec("dense-fixed-target", "Fig. 4A: 50 dynamic + 5 static, fixed target",
                     dense_field),
        ScenarioSpec("moving-target", "Fig. 4E: as Fig. 4A with a moving target",
                     lambda seed: dense_field(seed, moving_target=True)),
        ScenarioSpec("vascular-phantom", "Fig. 4F: walls, 10 px cells, flow; up- then downstream",
                     vascular_phantom, max_frames=2500, arrival_radius=10.0),
    )
}  # fmt: skip


def get_scenario(name: str) -> ScenarioSpec:
    """The scenario called ``name``; raises KeyError listing the known names."""
    if name not in SCENARIOS:
        raise KeyError(f"unknown scenario {name!r}; choose from {', '.join(SCENARIOS)}")
    return SCENARIOS[name]
