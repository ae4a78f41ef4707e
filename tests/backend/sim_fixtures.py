"""A small, sparse scenario for fast end-to-end tests (500×500 px, 6 obstacles)."""

from __future__ import annotations

from backend.scenarios.registry import ScenarioSpec
from hardware.sim.scenes import Scene, open_field


def tiny_scene(seed: int) -> Scene:
    return open_field(
        seed,
        name="tiny",
        size=(500, 500),
        n_dynamic=4,
        n_static=2,
        radius_range=(15.0, 25.0),
        speed_range=(1.0, 3.0),
        robot_radius=10.0,
        robot_speed=8.0,
    )


TINY = ScenarioSpec("tiny", "500×500 px, 4 dynamic + 2 static", tiny_scene, max_frames=250)
