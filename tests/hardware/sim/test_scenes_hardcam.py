"""The hard-camera suite's scenes (``hardware/sim/scenes.py``): touching pairs of cells, and the
robot starting against a vessel wall."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hardware.sim.scenes import (
    dense_field,
    open_field,
    vascular_phantom,
    wall_contact,
    with_touching,
)


def _gaps(pos: np.ndarray, radius: np.ndarray) -> np.ndarray:
    d = np.hypot(*(pos[:, None, :] - pos[None, :, :]).transpose(2, 0, 1))
    gap = d - radius[:, None] - radius[None, :]
    np.fill_diagonal(gap, np.inf)
    return gap


@settings(max_examples=15)
@given(st.integers(0, 10_000), st.integers(1, 12))
def test_touching_pairs_are_in_contact_share_a_velocity_and_overlap_nothing(
    seed: int, pairs: int
) -> None:
    before = dense_field(seed)
    n = before.world.obstacles.n
    scene = with_touching(dense_field(seed), pairs, seed)
    d = scene.world.obstacles
    assert d.n == n and np.array_equal(d.radius, before.world.obstacles.radius)
    gap = _gaps(d.pos, d.radius)
    assert gap.min() > -1e-9  # nothing overlaps
    touching = np.argwhere(np.abs(gap) < 1e-9)
    partners = {tuple(sorted(p)) for p in touching.tolist()}
    assert len(partners) >= pairs
    for i, j in partners:
        assert np.array_equal(d.vel[i], d.vel[j])
    assert np.array_equal(scene.world.drift, d.vel)
    start = scene.world.robot.pos
    assert (np.hypot(*(d.pos - start).T) - d.radius).min() >= scene.world.robot.radius_px


def test_touching_pairs_stay_in_contact_as_they_drift() -> None:
    scene = with_touching(dense_field(3), 10, 3)
    d = scene.world.obstacles
    pairs = np.argwhere(np.abs(_gaps(d.pos, d.radius)) < 1e-9)
    scene.world.step()
    moved = scene.world.obstacles
    # one frame on, most doublets still touch (a wall or a third cell may part a few)
    still = sum(abs(_gaps(moved.pos, moved.radius)[i, j]) < 1e-6 for i, j in pairs)
    assert still >= 0.8 * len(pairs)


def test_touching_is_refused_without_enough_moving_cells() -> None:
    scene = open_field(0, size=(500, 500), n_dynamic=3, n_static=2, radius_range=(10, 20))
    with pytest.raises(ValueError, match="3 moving cells, too few for 2 pairs"):
        with_touching(scene, 2, 0)
    assert with_touching(scene, 0, 0) is scene


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_robot_starts_against_the_wall_but_not_in_contact(seed: int) -> None:
    scene = wall_contact(seed)
    world = scene.world
    assert world.phantom is not None and world.phantom.name == "straight"
    r = world.robot.radius_px
    gap = float(world.phantom.contact.distance(world.robot.pos[None, :])[0]) - r
    assert 1.5 <= gap <= 2.0
    plain = vascular_phantom(seed, phantom="straight")
    assert np.linalg.norm(world.robot.pos - plain.world.robot.pos) < 120  # the nearest wall
    cells = world.obstacles
    clearance = np.hypot(*(cells.pos - world.robot.pos).T) - cells.radius - r
    assert clearance.min() > 0
    snap = world.step()
    assert snap.wall_collisions == 0 and snap.collisions == 0
