"""The scenes issue #14 item 4 added: rectangles (Fig. S9B), the chip's flow channel (Fig. 8A)
and blood (Fig. 7H); and the disk scenes' physics unchanged by them."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from hardware.protocols import FieldCommand
from hardware.sim.pump import SimPump
from hardware.sim.rects import signed_distance
from hardware.sim.render import Renderer
from hardware.sim.robot import FLOW_COUPLING
from hardware.sim.scenes import PAPER_FLOW_UL_MIN, SCENES, blood, chip_channel, dense_field

REFERENCE = Path(__file__).with_name("reference_dense_seed3.json")


def test_the_disk_physics_is_the_one_recorded_before_rectangles_existed() -> None:
    ref = json.loads(REFERENCE.read_text())
    world = dense_field(3).world
    robot = []
    for n in range(100):
        world.apply(FieldCommand.roll_toward(0.7 + 0.05 * n, 26.9, 5.0))
        snap = world.step()
        robot.append(snap.robot_pos.tolist())
    assert robot == ref["robot"]  # bit for bit
    assert snap.obstacle_pos.tolist() == ref["obstacles"]
    assert snap.collisions == ref["collisions"]


@pytest.mark.parametrize("name", ["rectangles", "flow-channel", "blood"])
def test_each_new_scene_is_deterministic_per_seed(name: str) -> None:
    a, b, c = (SCENES[name](s).world for s in (4, 4, 5))
    for w in (a, b, c):
        for _ in range(5):
            w.step()
    sa, sb, sc = a.snapshot(), b.snapshot(), c.snapshot()
    assert sa.robot_pos.tolist() == sb.robot_pos.tolist()
    assert sa.obstacle_pos.tolist() == sb.obstacle_pos.tolist()
    assert sa.rects.pos.tolist() == sb.rects.pos.tolist()
    if name != "flow-channel":  # an empty channel is the same for every seed
        assert (sa.obstacle_pos.tolist(), sa.rects.pos.tolist()) != (
            sc.obstacle_pos.tolist(),
            sc.rects.pos.tolist(),
        )


@pytest.mark.parametrize("seed", range(6))
def test_rectangles_start_and_goal_are_clear_of_every_rectangle(seed: int) -> None:
    scene = SCENES["rectangles"](seed)
    s = scene.world.snapshot()
    assert scene.name == "rectangles" and s.rects.n == 55 and len(s.obstacle_pos) == 0
    assert s.rects.static.sum() == 5
    for p in (s.robot_pos, *s.targets):
        assert signed_distance(p, s.rects).min() > 2.0 * s.robot_radius
    aspect = s.rects.half.max(axis=1) / s.rects.half.min(axis=1)
    assert aspect.max() > 2.0 and np.ptp(s.rects.angle) > 1.0  # varied shapes and headings


def test_rectangles_move_and_stay_inside_the_arena() -> None:
    world = SCENES["rectangles"](2).world
    first = world.snapshot().rects.pos.copy()
    for _ in range(300):
        snap = world.step()
    corners = snap.rects.corners()
    assert (corners >= -1e-6).all() and (corners <= 2000 + 1e-6).all()
    moved = np.hypot(*(snap.rects.pos - first).T)
    assert (moved[~snap.rects.static] > 0).all() and (moved[snap.rects.static] == 0).all()


def test_the_renderer_draws_a_rectangle_dark_with_a_bright_halo() -> None:
    world = SCENES["rectangles"](0).world
    snap = world.snapshot()
    gray = Renderer.for_world(world).render(snap)[:, :, 0].astype(float)
    r = snap.rects
    k = int(np.argmax(r.half.min(axis=1)))  # the thickest one
    c, (u, v) = r.pos[k], r.axes[k]
    a, b = r.half[k]
    inside = c + 0.7 * a * u  # in the dark body, outside the lighter core
    halo = c + (b + 1.0) * v  # 1 px beyond the long face
    far = c + (b + 8.0) * v

    def at(p: np.ndarray) -> float:
        return float(gray[int(round(p[1])), int(round(p[0]))])

    assert at(inside) < 110 < at(far)
    assert at(halo) > at(far) - 20  # the bright ring, as round cells have


def test_the_chip_is_1000_um_wide_and_the_pump_converts_its_rate() -> None:
    scene = chip_channel(0)
    pump = SimPump(scene.world)
    assert pump.channel.width_um == pytest.approx(1000.0)
    assert pump.channel.depth_um == 200.0
    assert pump.mean_speed_um_s == pytest.approx(400.0)  # 4.8 µL/min (Fig. 7H)
    assert scene.frequencies_hz == (40.0, 40.0)
    assert scene.world.speed_for_frequency(40.0) == pytest.approx(113.0 * 0.04 / 0.625)


@pytest.mark.parametrize("rate", [PAPER_FLOW_UL_MIN, 2.4, -1.2, 0.0])
def test_an_idle_robot_on_the_axis_drifts_at_c_times_the_peak_flow(rate: float) -> None:
    world = chip_channel(0, flow_ul_min=rate).world
    start = world.robot.pos.copy()
    world.step()
    u_mean = rate * 1e9 / 60.0 / (1000.0 * 200.0)  # Q / (w·D) [µm/s]
    expected = FLOW_COUPLING * 1.5 * u_mean * 0.04 / 0.625  # c · 1.5 ū [px/frame]
    # (d/h)² ≈ 4e-7 off the axis: the centreline flow's distance is to its sampled axis
    assert world.robot.pos[0] - start[0] == pytest.approx(expected, rel=1e-6, abs=1e-12)
    assert world.robot.pos[1] == pytest.approx(start[1], abs=1e-9)


def test_blood_cells_are_red_cells_in_the_lumen_carried_at_their_height() -> None:
    scene = blood(1)
    world = scene.world
    assert scene.look.rbc == 1.0 and scene.camera(scene.look).rbc == 1.0
    assert world.obstacles.n == 150 and not world.obstacles.static.any()
    assert world.obstacles.radius == pytest.approx(np.full(150, 3.91 / 0.625))
    assert world.phantom is not None
    lumen = world.phantom.contact.distance(world.obstacles.pos)
    assert (lumen > world.obstacles.radius).all()
    c = world.coupling
    assert c is not None
    low, high = (6 * z * (1 - z) for z in (3.91 / 200.0, 10.0 / 200.0))
    assert (c >= low - 1e-12).all() and (c <= high + 1e-12).all() and np.ptp(c) > 0.1
    pos = world.obstacles.pos.copy()
    world.step()
    moved = world.obstacles.pos - pos
    free = np.hypot(*moved.T) > 0
    u = world.flow.velocity(pos)
    expected = c[:, None] * u
    close = np.isclose(moved, expected, atol=1e-9).all(axis=1)
    assert close.sum() > 140  # all but the few that met a neighbour, the robot or a wall
    assert free.all()


@pytest.mark.parametrize("seed", range(4))
def test_blood_start_and_targets_are_clear_of_the_cells(seed: int) -> None:
    s = blood(seed).world.snapshot()
    for p in (s.robot_pos, *s.targets):
        gap = np.hypot(*(s.obstacle_pos - p).T) - s.obstacle_radius - s.robot_radius
        assert gap.min() > s.robot_radius
    assert s.targets[0][0] < s.robot_pos[0] < 2000  # upstream first (flow runs +x)
    assert s.targets[1][0] > s.targets[0][0]
    assert math.isclose(s.targets[0][1], s.robot_pos[1])
