"""Elastic disk dynamics: conservation, walls, static disks, no tunnelling, placement."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

from hardware.sim.disks import Disks, random_disks, step_disks


def _momentum(d: Disks) -> NDArray[np.float64]:
    m = d.radius**2
    p: NDArray[np.float64] = (m[:, None] * d.vel).sum(axis=0)
    return p


def _energy(d: Disks) -> float:
    return float(0.5 * (d.radius**2 * (d.vel**2).sum(axis=1)).sum())


@settings(max_examples=40, deadline=None)
@given(
    r1=st.floats(5, 50),
    r2=st.floats(5, 50),
    v1=st.tuples(st.floats(-8, 8), st.floats(-8, 8)),
    v2=st.tuples(st.floats(-8, 8), st.floats(-8, 8)),
    offset=st.floats(-0.9, 0.9),
)
def test_pair_collision_conserves_momentum_and_energy(
    r1: float,
    r2: float,
    v1: tuple[float, float],
    v2: tuple[float, float],
    offset: float,
) -> None:
    # Oblique approach in free space (no walls): same vy, so the pair always meets.
    gap = r1 + r2 + 2.0
    pos = np.array([[0.0, 0.0], [gap, offset * (r1 + r2)]])
    vel = np.array([[abs(v1[0]) + 1.0, v1[1]], [-abs(v2[0]) - 1.0, v1[1]]])
    d = Disks(pos, vel, np.array([r1, r2]), np.zeros(2, dtype=bool))
    p0, e0 = _momentum(d), _energy(d)
    hits = sum(step_disks(d, bounds=None) for _ in range(30))
    np.testing.assert_allclose(_momentum(d), p0, rtol=1e-9, atol=1e-9 * (1 + abs(p0).max()))
    assert abs(_energy(d) - e0) <= 1e-9 * max(e0, 1.0)
    assert hits >= 1


def test_many_disks_conserve_energy_with_walls() -> None:
    rng = np.random.default_rng(3)
    d = random_disks(rng, 50, 0, (25, 50), (4, 8), (2000, 2000))
    e0 = _energy(d)
    contacts = sum(step_disks(d, (2000, 2000)) for _ in range(300))
    assert contacts > 0
    assert abs(_energy(d) - e0) <= 1e-9 * e0
    assert np.all(d.pos >= d.radius[:, None] - 1e-9)
    assert np.all(d.pos <= 2000 - d.radius[:, None] + 1e-9)


def test_static_disk_never_moves_and_reflects() -> None:
    d = Disks(
        np.array([[100.0, 100.0], [150.0, 100.0]]),
        np.array([[0.0, 0.0], [-5.0, 0.0]]),
        np.array([20.0, 10.0]),
        np.array([True, False]),
    )
    for _ in range(20):
        step_disks(d, (400, 400))
    np.testing.assert_array_equal(d.pos[0], [100.0, 100.0])
    assert d.vel[1, 0] > 0 and abs(np.hypot(*d.vel[1]) - 5.0) < 1e-9


def test_no_tunnelling_fast_small_disk_through_static_wall_of_disks() -> None:
    # A row of touching static disks forms a wall; a small disk at top speed must never pass.
    wall = np.array([[200.0, y] for y in np.arange(0.0, 401.0, 20.0)])
    pos = np.vstack([wall, [[100.0, 195.0]]])
    vel = np.vstack([np.zeros_like(wall), [[40.0, 3.0]]])  # 40 px/frame vs radius 5
    radius = np.concatenate([np.full(len(wall), 10.0), [5.0]])
    static = np.arange(len(pos)) < len(wall)
    d = Disks(pos, vel, radius, static)
    for _ in range(200):
        step_disks(d, (400, 400))
        assert d.pos[-1, 0] < 200.0
        gaps = np.linalg.norm(d.pos[:-1] - d.pos[-1], axis=1) - (radius[:-1] + 5.0)
        assert gaps.min() > -0.5


def test_no_tunnelling_between_two_fast_moving_disks() -> None:
    d = Disks(
        np.array([[50.0, 100.0], [350.0, 100.0]]),
        np.array([[30.0, 0.0], [-30.0, 0.0]]),
        np.array([5.0, 5.0]),
        np.zeros(2, dtype=bool),
    )
    for _ in range(40):
        step_disks(d, (400, 200))
        assert d.pos[0, 0] < d.pos[1, 0]
        assert np.linalg.norm(d.pos[0] - d.pos[1]) > 10.0 - 0.5


def test_random_disks_placement_and_directions() -> None:
    rng = np.random.default_rng(7)
    keep = [(60.0, 60.0, 80.0), (1940.0, 1940.0, 80.0)]
    d = random_disks(rng, 50, 5, (25, 50), (4, 8), (2000, 2000), keep_clear=keep)
    assert d.n == 55 and d.static.sum() == 5
    dist = np.linalg.norm(d.pos[:, None] - d.pos[None], axis=2) + np.eye(55) * 1e9
    assert np.all(dist >= d.radius[:, None] + d.radius[None] - 1e-9)
    for x, y, r in keep:
        assert np.all(np.linalg.norm(d.pos - [x, y], axis=1) >= d.radius + r)
    speed = np.linalg.norm(d.vel[:50], axis=1)
    assert np.all((speed >= 4) & (speed <= 8))
    k = np.arctan2(d.vel[:50, 1], d.vel[:50, 0]) / (2 * np.pi / 16)
    np.testing.assert_allclose(k, np.round(k), atol=1e-9)
    assert np.all(d.vel[50:] == 0)


def test_random_disks_is_seeded() -> None:
    a = random_disks(np.random.default_rng(1), 10, 2, (5, 9), (1, 2), (300, 300))
    b = random_disks(np.random.default_rng(1), 10, 2, (5, 9), (1, 2), (300, 300))
    np.testing.assert_array_equal(a.pos, b.pos)
    np.testing.assert_array_equal(a.vel, b.vel)
