"""Every paper scene is a scenario, defined once (hardware.sim.scenes.SCENES)."""

from __future__ import annotations

import numpy as np

from backend.scenarios.registry import SCENARIOS
from hardware.sim.scenes import SCENES


def test_the_registry_wraps_the_one_scene_table() -> None:
    assert list(SCENARIOS) == list(SCENES)
    assert all(spec.build is SCENES[name] for name, spec in SCENARIOS.items())
    for name in ("straight-phantom", "curved-phantom", "phantom-moving-target", "maze",
                 "single-obstacle"):  # fmt: skip
        assert name in SCENARIOS


def test_the_single_obstacle_crosses_the_diagonal_near_the_robot() -> None:
    for seed in range(5):
        world = SCENES["single-obstacle"](seed).world
        s = world.snapshot()
        pos, vel = s.obstacle_pos[0], s.obstacle_vel[0]
        start, goal = s.robot_pos, s.targets[0]
        u = (goal - start) / np.linalg.norm(goal - start)
        across = np.array([-u[1], u[0]])
        assert np.dot(pos - start, across) * np.dot(vel, across) < 0  # heading for the path
        frames = -np.dot(pos - start, across) / np.dot(vel, across)
        meet = pos + frames * vel  # where it crosses the diagonal, near the midpoint
        assert np.linalg.norm(meet - 0.5 * (start + goal)) < 1.0


def test_maze_and_moving_phantom_target_stay_in_the_lumen() -> None:
    maze = SCENES["maze"](0).world
    s = maze.snapshot()
    assert maze.phantom is not None
    lumen = maze.phantom.contact
    assert (lumen.distance(np.vstack([s.robot_pos, s.targets])) > s.robot_radius).all()
    assert len(s.obstacle_pos) == 0
    moving = SCENES["phantom-moving-target"](0).world
    assert moving.phantom is not None
    first = moving.snapshot().targets[1].copy()
    for _ in range(50):
        snap = moving.step()
    assert snap.targets[1][0] - first[0] == 50.0 and snap.targets[1][1] == first[1]
    assert moving.phantom.contact.distance(snap.targets[1:2])[0] > 0
