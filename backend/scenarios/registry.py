"""Scenario registry for ``parkour sim``: the navigation settings of each paper figure on top
of the scene builders of :data:`hardware.sim.scenes.SCENES`, the one place scenes are defined.

Each :class:`ScenarioSpec` builds a seeded :class:`hardware.sim.scenes.Scene` and carries the
navigation settings of that figure (AGP α, arrival radius γ [px], wall grid g [px], frame
budget).  Local-only versus with-AGP is not a scenario but ``--no-global`` on any of them
(Fig. 6D, Fig. S10).  ``flow_ul_min`` sets the syringe pump of a scene with a channel
(``parkour sim --flow-ul-min``), converted through the channel's cross-section by
:class:`hardware.sim.pump.SimPump`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from hardware.sim.pump import SimPump, has_channel
from hardware.sim.scenes import SCENES, Scene


@dataclass(frozen=True, slots=True)
class ScenarioSpec:
    """One named scenario.  ``scene(seed)`` returns a fresh seeded scene (``build(seed)``,
    then the pump at ``flow_ul_min`` [µL/min] when set)."""

    name: str
    help: str
    build: Callable[[int], Scene]
    max_frames: int = 1500
    alpha: float = 6.0
    arrival_radius: float = 20.0
    wall_grid: int = 30
    flow_ul_min: float | None = None

    def scene(self, seed: int) -> Scene:
        """The seeded scene, its channel fed at ``flow_ul_min`` when that is set (ValueError
        for a scene without a channel)."""
        scene = self.build(seed)
        if self.flow_ul_min is not None:
            if not has_channel(scene.world):
                raise ValueError(f"{self.name} has no channel to pump through")
            SimPump(scene.world).set_flow(self.flow_ul_min)
        return scene


def _spec(name: str, help: str, **settings: float) -> ScenarioSpec:
    return ScenarioSpec(name, help, SCENES[name], **settings)  # type: ignore[arg-type]


PHANTOM = {"max_frames": 2500, "arrival_radius": 10.0}

SCENARIOS: dict[str, ScenarioSpec] = {
    s.name: s
    for s in (
        _spec("static-field", "Fig. S6: 30 static obstacles, online replanning"),
        _spec("random-motion", "Fig. S7A: 30 slowly moving obstacles, 2-4 px/frame"),
        _spec("common-direction", "Fig. S7B: 30 obstacles drifting along 3π/4, 2-4 px/frame"),
        _spec("dense-fixed-target", "Fig. 6A: 50 dynamic + 5 static, fixed target"),
        _spec("moving-target", "Fig. 6E: as Fig. 6A with a moving target"),
        _spec("vascular-phantom", "Fig. 6F: bifurcation, 10 px cells, flow; up- then downstream",
              **PHANTOM),
        _spec("straight-phantom", "Fig. S7C: straight channel, cells, flow", **PHANTOM),
        _spec("curved-phantom", "Fig. S7E: curved vessel, cells, flow", **PHANTOM),
        _spec("phantom-moving-target", "Fig. S7D: straight channel, target 2 moves downstream",
              **PHANTOM),
        _spec("maze", "Fig. S5E: corridors with dead ends, static, no flow", max_frames=2500,
              arrival_radius=10.0),
        _spec("single-obstacle", "Fig. S10A: one obstacle crossing the path (try --no-global)",
              max_frames=600),
        _spec("wall-contact", "hard camera: as straight-phantom, the robot starting against "
              "the wall", **PHANTOM),
        _spec("rectangles", "Fig. S9B: as Fig. 6A with 50 moving + 5 static rectangles"),
        _spec("flow-channel", "Fig. 8A: the 1000 µm chip channel, 4.8 µL/min (--flow-ul-min); "
              "down- then upstream at 40 Hz", max_frames=2500, arrival_radius=10.0),
        _spec("blood", "Fig. 7H: the chip channel with flowing red blood cells; up- then "
              "downstream at 40 Hz", **PHANTOM),
    )
}  # fmt: skip


def get_scenario(name: str) -> ScenarioSpec:
    """The scenario called ``name``; raises KeyError listing the known names."""
    if name not in SCENARIOS:
        raise KeyError(f"unknown scenario {name!r}; choose from {', '.join(SCENARIOS)}")
    return SCENARIOS[name]
