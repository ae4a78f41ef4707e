"""World: determinism, obstacle contact, collision counting, phantom scenes, scenes' speeds."""

from __future__ import annotations

import math
import threading

import numpy as np
import pytest

from hardware.protocols import FieldCommand
from hardware.sim.disks import Disks
from hardware.sim.robot import PRESETS, RollingRobot, Scale
from hardware.sim.scenes import SCENES, dense_field, open_field, vascular_phantom
from hardware.sim.world import Target, World


def _run(seed: int, frames: int = 60) -> tuple[np.ndarray, np.ndarray, int]:
    scene = dense_field(seed)
    w = scene.world
    w.apply(FieldCommand.roll_toward(math.pi / 4, scene.frequencies_hz[0], 5.0))
    for _ in range(frames):
        snap = w.step()
    return snap.robot_pos, snap.obstacle_pos, snap.collisions


def test_world_is_deterministic_under_seed() -> None:
    a, b = _run(11), _run(11)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    assert a[2] == b[2]
    assert not np.array_equal(_run(12)[1], a[1])


def test_dense_field_matches_paper_table() -> None:
    scene = dense_field(3)
    s = scene.world.snapshot()
    assert s.size == (2000, 2000) and s.robot_radius == 25.0
    assert len(s.obstacle_pos) == 55 and s.obstacle_static.sum() == 5
    assert s.obstacle_radius.min() >= 25 and s.obstacle_radius.max() <= 50
    speed = np.hypot(*s.obstacle_vel[~s.obstacle_static].T)
    assert speed.min() >= 4 and speed.max() <= 8
    assert s.robot_pos[0] < 200 and s.robot_pos[1] < 200
    assert s.targets[0][0] > 1800 and s.targets[0][1] > 1800
    assert scene.world.speed_for_frequency(scene.frequencies_hz[0]) == pytest.approx(10.0)


def test_robot_rolls_at_commanded_px_speed_in_empty_world() -> None:
    scene = open_field(0, n_dynamic=0, n_static=0)
    w = scene.world
    w.apply(FieldCommand.roll_toward(math.pi / 4, scene.frequencies_hz[0], 5.0))
    v = [np.hypot(*w.step().robot_vel) for _ in range(20)]
    assert v == pytest.approx([10.0] * 20)


def _blocked_world() -> World:
    params = PRESETS["no-flow-35hz"]
    robot = RollingRobot(np.array([100.0, 200.0]), 25.0, Scale.for_robot(5.0, 25.0), params)
    wall = Disks(np.array([[300.0, 200.0]]), np.zeros((1, 2)), np.array([40.0]), np.array([True]))
    return World((1000, 400), robot, wall, targets=(Target(np.array([900.0, 200.0])),))


def test_robot_cannot_pass_through_obstacle_and_collision_counted_once() -> None:
    w = _blocked_world()
    w.apply(FieldCommand.roll_toward(0.0, w.frequency_for_speed(10.0), 5.0))
    for _ in range(60):
        s = w.step()
        assert np.hypot(*(s.robot_pos - [300.0, 200.0])) >= 65.0 - 1e-6
    assert s.robot_pos[0] < 300.0
    assert s.collisions == 1 and s.contact_frames > 30 and s.in_contact


def test_fast_obstacle_does_not_tunnel_through_robot() -> None:
    params = PRESETS["no-flow-35hz"]
    robot = RollingRobot(np.array([500.0, 200.0]), 8.0, Scale.for_robot(5.0, 8.0), params)
    bullet = Disks(np.array([[100.0, 200.0]]), np.array([[20.0, 0.0]]), np.array([5.0]),
                   np.array([False]))  # fmt: skip
    w = World((1000, 400), robot, bullet)
    for _ in range(40):
        s = w.step()
        assert np.hypot(*(s.robot_pos - s.obstacle_pos[0])) >= 13.0 - 0.5
    assert s.collisions >= 1


def test_moving_target_moves_and_snapshot_is_a_copy() -> None:
    scene = dense_field(5, moving_target=True)
    w = scene.world
    s0 = w.snapshot()
    s0.robot_pos[:] = -1.0
    s1 = w.step()
    assert np.hypot(*s1.target_vel[0]) == pytest.approx(3.0)
    assert not np.array_equal(s1.targets, s0.targets)
    assert s1.robot_pos[0] > 0


def test_vascular_scene_cells_stay_in_lumen_and_robot_in_vessel() -> None:
    scene = vascular_phantom(2)
    w = scene.world
    assert scene.speeds_px == (3.0, 5.0)
    ph = w.phantom
    assert ph is not None
    start = w.snapshot().robot_pos
    upstream = math.atan2(*(w.targets[0].pos - start)[::-1])
    w.apply(FieldCommand.roll_toward(upstream, scene.frequencies_hz[0], 5.0))
    for _ in range(150):
        s = w.step()
        moving = ~s.obstacle_static
        d = ph.contact.distance(s.obstacle_pos[moving])
        assert np.all(d >= s.obstacle_radius[moving] - 1.5)
        assert ph.contact.distance(s.robot_pos[None])[0] >= s.robot_radius - 1.5
    assert np.all(s.obstacle_vel[moving][:, 0] > -1.0)  # advected left → right
    assert np.hypot(*(s.robot_pos - start)) > 100.0


def test_step_and_apply_are_thread_safe() -> None:
    w = dense_field(1).world
    stop = threading.Event()

    def drive() -> None:
        k = 0
        while not stop.is_set():
            w.apply(FieldCommand.roll_toward(k * 0.1, 20.0, 5.0))
            k += 1

    t = threading.Thread(target=drive)
    t.start()
    try:
        for _ in range(50):
            s = w.step()
            assert np.isfinite(s.robot_pos).all()
    finally:
        stop.set()
        t.join()
    assert w.frame == 50


@pytest.mark.parametrize("name", sorted(SCENES))
def test_every_named_scene_builds_with_clear_start_and_targets(name: str) -> None:
    scene = SCENES[name](0)
    s = scene.world.snapshot()
    assert scene.name == name
    assert len(scene.speeds_px) == len(scene.frequencies_hz) == len(s.targets) >= 1
    for p in (s.robot_pos, *s.targets):
        gap = np.hypot(*(s.obstacle_pos - p).T) - s.obstacle_radius - s.robot_radius
        assert gap.size == 0 or gap.min() > 0
    for v, f in zip(scene.speeds_px, scene.frequencies_hz, strict=True):
        assert scene.world.speed_for_frequency(f) == pytest.approx(v)
