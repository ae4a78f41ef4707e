"""Rectangular obstacles (Fig. S9B): signed distance, push-out, walls, elastic collisions,
placement, and the world's contact test against the true rectangle."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

from hardware.protocols import FieldCommand
from hardware.sim.disks import Disks
from hardware.sim.rects import (
    Rects,
    overlap,
    push_out_of_rects,
    random_rects,
    signed_distance,
    step_rects,
)
from hardware.sim.robot import PRESETS, RollingRobot, Scale
from hardware.sim.world import World


def _rects(pos: object, vel: object, half: object, angle: object, static: object) -> Rects:
    f = np.float64
    return Rects(np.array(pos, f), np.array(vel, f), np.array(half, f), np.array(angle, f),
                 np.array(static, bool))  # fmt: skip


def _one(cx: float, cy: float, a: float, b: float, angle: float, vx: float = 0.0,
         vy: float = 0.0, static: bool = False) -> Rects:  # fmt: skip
    return _rects([[cx, cy]], [[vx, vy]], [[a, b]], [angle], [static])


def _cross(u: NDArray[np.float64], v: NDArray[np.float64]) -> float:
    return float(u[0] * v[1] - u[1] * v[0])


def _brute_distance(p: NDArray[np.float64], r: Rects, step: float = 0.02) -> float:
    """Signed distance by sampling the outline every ``step`` px; inside by the edge cross
    products of the corners (counter-clockwise in image axes: all of one sign inside)."""
    c = r.corners()[0]
    pts = []
    for i in range(4):
        e = c[(i + 1) % 4] - c[i]
        t = np.linspace(0.0, 1.0, int(np.hypot(*e) / step) + 2)[:, None]
        pts.append(c[i] + t * e)
    outline = np.concatenate(pts)
    d = float(np.hypot(*(outline - p).T).min())
    cross = [_cross(c[(i + 1) % 4] - c[i], p - c[i]) for i in range(4)]
    inside = all(x < 0 for x in cross) or all(x > 0 for x in cross)
    return -d if inside else d


@settings(max_examples=150)
@given(
    a=st.floats(1.0, 60.0),
    b=st.floats(1.0, 60.0),
    angle=st.floats(0.0, 2 * math.pi),
    px=st.floats(-100.0, 100.0),
    py=st.floats(-100.0, 100.0),
)
def test_the_signed_distance_matches_a_sampled_outline(
    a: float, b: float, angle: float, px: float, py: float
) -> None:
    r = _one(3.0, -2.0, a, b, angle)
    p = np.array([px, py])
    exact = float(signed_distance(p, r)[0, 0])
    assert exact == pytest.approx(_brute_distance(p, r), abs=0.02)


def test_known_distances_to_an_axis_aligned_rectangle() -> None:
    r = _one(0.0, 0.0, 10.0, 5.0, 0.0)
    pts = np.array([[13.0, 9.0], [0.0, 0.0], [10.0, 0.0], [0.0, -8.0], [-12.0, 1.0]])
    assert signed_distance(pts, r)[:, 0] == pytest.approx([5.0, -5.0, 0.0, 3.0, 2.0])
    turned = _one(0.0, 0.0, 10.0, 5.0, math.pi / 2)  # now 10 px along y
    assert signed_distance(np.array([[0.0, 12.0], [7.0, 0.0]]), turned)[:, 0] == pytest.approx(
        [2.0, 2.0]
    )


@settings(max_examples=80)
@given(
    angle=st.floats(0.0, math.pi),
    px=st.floats(-40.0, 40.0),
    py=st.floats(-40.0, 40.0),
    radius=st.floats(1.0, 15.0),
)
def test_push_out_leaves_the_disc_just_touching(
    angle: float, px: float, py: float, radius: float
) -> None:
    r = _one(0.0, 0.0, 30.0, 8.0, angle)
    pos = np.array([px, py])
    before = float(signed_distance(pos, r)[0, 0])
    touched = push_out_of_rects(pos, radius, r)
    after = float(signed_distance(pos, r)[0, 0])
    assert touched == ({0} if before < radius - 1e-9 else set())
    assert after >= radius - 1e-6
    if touched:
        assert after == pytest.approx(radius, abs=1e-6)  # moved out, not further


def test_a_rectangle_bounces_off_the_border_by_its_extent() -> None:
    angle = math.radians(30.0)
    r = _one(0.0, 50.0, 20.0, 6.0, angle, vx=-3.0)
    ext = float(r.extent[0, 0])  # |cos θ|·a + |sin θ|·b
    assert ext == pytest.approx(20.0 * math.cos(angle) + 6.0 * math.sin(angle))
    r.pos[0, 0] = ext + 1.0
    step_rects(r, (200.0, 100.0))
    assert r.vel[0].tolist() == pytest.approx([3.0, 0.0])
    assert r.pos[0, 0] == pytest.approx(ext + 2.0)  # mirrored about x = extent
    assert r.angle[0] == angle  # translation only


def test_equal_squares_head_on_exchange_their_velocities() -> None:
    r = _rects([[0.0, 0.0], [25.0, 0.0]], [[2.0, 0.0], [-2.0, 0.0]], [[10.0, 10.0]] * 2,
               [0.0, 0.0], [False, False])  # fmt: skip
    hits = sum(step_rects(r) for _ in range(5))
    assert hits == 1
    assert r.vel.ravel().tolist() == pytest.approx([-2.0, 0.0, 2.0, 0.0])


def test_a_static_rectangle_reflects_a_moving_one_along_its_face_normal() -> None:
    r = _rects([[0.0, 0.0], [0.0, 20.0]], [[0.0, 0.0], [1.5, -3.0]], [[40.0, 5.0], [5.0, 5.0]],
               [0.0, 0.0], [True, False])  # fmt: skip
    for _ in range(10):
        step_rects(r)
    assert r.vel[1].tolist() == pytest.approx([1.5, 3.0])  # the y component reversed
    assert r.pos[0].tolist() == [0.0, 0.0] and r.vel[0].tolist() == [0.0, 0.0]


def _momentum(r: Rects) -> NDArray[np.float64]:
    m = 4.0 * r.half[:, 0] * r.half[:, 1]
    p: NDArray[np.float64] = (m[:, None] * r.vel).sum(axis=0)
    return p


def _energy(r: Rects) -> float:
    m = 4.0 * r.half[:, 0] * r.half[:, 1]
    return float(0.5 * (m * (r.vel**2).sum(axis=1)).sum())


@settings(max_examples=15)
@given(seed=st.integers(0, 10_000))
def test_a_crowd_conserves_momentum_and_energy_and_never_interpenetrates(seed: int) -> None:
    rng = np.random.default_rng(seed)
    r = random_rects(rng, 25, 0, (20.0, 60.0), (1.0, 4.0), (2.0, 6.0), (500.0, 500.0), gap=1.0)
    p0, e0 = _momentum(r), _energy(r)
    hits = 0
    for _ in range(40):
        hits += step_rects(r)  # free space: no walls
        for i in range(r.n):
            for j in range(i + 1, r.n):
                hit = overlap(r, i, j)
                assert hit is None or hit[0] < 1e-6  # resolved in the same step
    assert _momentum(r) == pytest.approx(p0, rel=1e-9, abs=1e-6)
    assert _energy(r) == pytest.approx(e0, rel=1e-9)


@settings(max_examples=20)
@given(seed=st.integers(0, 10_000))
def test_placement_keeps_rectangles_apart_inside_and_off_the_clear_circles(seed: int) -> None:
    rng = np.random.default_rng(seed)
    clear = [(60.0, 60.0, 50.0), (940.0, 940.0, 50.0)]
    r = random_rects(rng, 20, 5, (50.0, 120.0), (1.0, 4.0), (4.0, 8.0), (1000.0, 1000.0),
                     keep_clear=clear, gap=2.0)  # fmt: skip
    corners = r.corners()
    assert (corners >= -1e-9).all() and (corners <= 1000.0 + 1e-9).all()
    assert all(overlap(r, i, j) is None for i in range(r.n) for j in range(i + 1, r.n))
    d = signed_distance(np.array([c[:2] for c in clear]), r)
    assert (d >= 52.0 - 1e-9).all()
    assert r.static.tolist() == [False] * 20 + [True] * 5
    speed = np.hypot(*r.vel[:20].T)
    assert ((speed >= 4.0) & (speed <= 8.0)).all() and (r.vel[20:] == 0).all()
    long, short = 2 * r.half.max(axis=1), 2 * r.half.min(axis=1)
    assert ((long >= 50.0) & (long <= 120.0)).all() and (long / short <= 4.0 + 1e-9).all()


def _world(rects: Rects, start: tuple[float, float], radius: float = 10.0) -> World:
    params = PRESETS["no-flow-35hz"]
    robot = RollingRobot(np.array(start), radius, Scale.for_robot(5.0, radius), params)
    return World((400, 400), robot, rects=rects)


def test_the_robot_collides_with_the_true_rectangle_not_its_bounding_circle() -> None:
    thin = _one(200.0, 200.0, 60.0, 5.0, 0.0, static=True)  # circumradius 60.2 px
    w = _world(thin, (200.0, 222.0))  # 17 px from the face, 22 px from the centre
    speed = w.frequency_for_speed(4.0)
    w.apply(FieldCommand.roll_toward(math.pi, speed, 5.0))  # along the face, −x
    for _ in range(5):
        s = w.step()
    assert s.collisions == 0 and not s.in_contact  # inside the circle, never touching
    w.apply(FieldCommand.roll_toward(-math.pi / 2, speed, 5.0))  # up, toward the face
    for _ in range(5):
        s = w.step()
    assert s.collisions == 1 and s.in_contact and s.contact_frames >= 1
    gap = float(signed_distance(s.robot_pos, s.rects)[0, 0])
    assert gap == pytest.approx(10.0, abs=1e-6)  # pushed out to touching


def test_a_moving_rectangle_pushes_the_robot_and_counts_one_collision() -> None:
    w = _world(_one(100.0, 200.0, 30.0, 10.0, 0.3, vx=5.0), (170.0, 200.0))
    for _ in range(30):
        s = w.step()
        assert float(signed_distance(s.robot_pos, s.rects)[0, 0]) >= 10.0 - 1e-6
    assert s.collisions == 1


def test_a_world_holds_disks_or_rectangles_not_both() -> None:
    params = PRESETS["no-flow-35hz"]
    robot = RollingRobot(np.array([50.0, 50.0]), 10.0, Scale.for_robot(5.0, 10.0), params)
    disks = Disks(np.array([[200.0, 200.0]]), np.zeros((1, 2)), np.array([10.0]),
                  np.array([False]))  # fmt: skip
    with pytest.raises(ValueError, match="no disks"):
        World((400, 400), robot, disks, rects=_one(300.0, 300.0, 10.0, 5.0, 0.0))


def test_a_rectangle_needs_positive_sides() -> None:
    with pytest.raises(ValueError, match="positive"):
        _one(0.0, 0.0, 10.0, 0.0, 0.0)
