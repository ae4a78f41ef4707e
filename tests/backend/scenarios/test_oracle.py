"""Oracle mode's safety zones (backend.scenarios.oracle): the one-frame buffer of each kind of
obstacle and the wall cells' radii."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from backend.scenarios.oracle import OracleObserver, wall_zones
from hardware.protocols import FieldCommand
from hardware.sim.world import WorldSnapshot

R = 8.0
V_M = 5.0  # commanded robot speed [px/frame]


def _snap(static: list[bool], wall: np.ndarray | None = None) -> WorldSnapshot:
    n = len(static)
    vel = np.array([[0.0, 0.0] if s else [3.0, 4.0] for s in static]).reshape(n, 2)
    return WorldSnapshot(
        frame=0,
        t=0.0,
        size=(300, 200),
        robot_pos=np.array([20.0, 20.0]),
        robot_vel=np.zeros(2),
        robot_radius=R,
        command=FieldCommand.off(),
        obstacle_pos=np.array([[100.0 + 40 * k, 100.0] for k in range(n)]).reshape(n, 2),
        obstacle_vel=vel,
        obstacle_radius=np.full(n, 10.0),
        obstacle_static=np.array(static, bool),
        targets=np.array([[250.0, 150.0]]),
        target_vel=np.zeros((1, 2)),
        wall=wall,
        collisions=0,
        wall_collisions=0,
        contact_frames=0,
        in_contact=False,
    )


def test_a_moving_cell_carries_the_fastest_cells_buffer_and_a_static_one_only_the_robots() -> None:
    snap = _snap([False, True, False])
    obs = OracleObserver(snap).observe(snap, V_M)
    fastest = 5.0  # |(3, 4)|
    assert obs.radii.tolist() == pytest.approx(
        [10 + R + V_M + fastest, 10 + R + V_M, 10 + R + V_M + fastest]
    )
    assert obs.body_radii is not None and obs.body_radii.tolist() == pytest.approx([10 + R] * 3)


def test_with_only_static_cells_the_buffer_is_the_robots_step() -> None:
    snap = _snap([True, True])
    obs = OracleObserver(snap).observe(snap, V_M)
    assert obs.radii.tolist() == pytest.approx([10 + R + V_M] * 2)


def test_full_wall_cells_follow_the_obstacles_with_the_papers_radius_and_no_velocity() -> None:
    wall = np.zeros((200, 300), np.uint8)
    wall[:30, :60] = 255  # two 30 px cells
    snap = _snap([False], wall)
    obs = OracleObserver(snap, wall_grid=30).observe(snap, V_M)
    assert len(obs.centers) == 3
    assert obs.centers[1:].tolist() == [[14.5, 14.5], [44.5, 14.5]]
    assert obs.radii[1:].tolist() == pytest.approx([0.5 * math.sqrt(2.0) * 30 + R] * 2)
    assert obs.velocities[1:].tolist() == [[0.0, 0.0], [0.0, 0.0]]


def test_a_cell_the_wall_only_clips_gets_the_circle_around_its_own_pixels() -> None:
    wall = np.zeros((60, 60), np.uint8)
    wall[:4, :60] = 255  # a 4 px band along the top edge: two cells, each 30 × 4 px of wall
    z = wall_zones(wall, 30, R)
    assert z.centers.tolist() == [[14.5, 1.5], [44.5, 1.5]]
    expected = 0.5 * math.hypot(29, 3) + 0.5 * math.sqrt(2.0) + R
    assert z.radii.tolist() == pytest.approx([expected] * 2)
    assert expected < 0.5 * math.sqrt(2.0) * 30 + R  # the paper's cell reaches 16 px further
    assert z.body.tolist() == z.radii.tolist()  # every wall pixel lies within it


@given(arrays(np.uint8, (47, 53), elements=st.sampled_from([0, 0, 0, 255])), st.integers(3, 31))
def test_every_wall_pixel_square_lies_in_its_cells_zone_less_the_robot(
    wall: np.ndarray, g: int
) -> None:
    z = wall_zones(wall, g, R)
    ys, xs = np.nonzero(wall)
    assert len(z.centers) == len({(y // g, x // g) for y, x in zip(ys, xs, strict=True)})
    cell_of = {(int(cy // g), int(cx // g)): k for k, (cx, cy) in enumerate(z.centers)}
    for y, x in zip(ys, xs, strict=True):
        k = cell_of[(int(y // g), int(x // g))]
        for dx, dy in ((-0.5, -0.5), (-0.5, 0.5), (0.5, -0.5), (0.5, 0.5)):  # the pixel's corners
            reach = math.hypot(x + dx - z.centers[k, 0], y + dy - z.centers[k, 1])
            assert reach <= z.radii[k] - R + 1e-9


def test_paper_zones_are_the_papers_circles_and_buffer() -> None:
    wall = np.zeros((200, 300), np.uint8)
    wall[:4, :60] = 255  # two cells the wall only clips
    snap = _snap([False, True], wall)
    obs = OracleObserver(snap, wall_grid=30, paper=True).observe(snap, V_M)
    assert obs.radii[:2].tolist() == pytest.approx([10 + R + V_M + 5.0] * 2)  # static too
    assert obs.centers[2:].tolist() == [[14.5, 14.5], [44.5, 14.5]]  # the cells' centres
    assert obs.radii[2:].tolist() == pytest.approx([0.5 * math.sqrt(2.0) * 30 + R] * 2)
    assert obs.body_radii is not None
    assert obs.body_radii[2:].tolist() == pytest.approx([0.5 * 30 + R] * 2)
