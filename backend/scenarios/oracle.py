"""Oracle mode: the navigator's observation built from the world's *true* state (no vision).

Safety radii follow the paper's simulation (RL-controller section, "Simulation environment"):
``r_i^sim = r_i + R + δ`` with the one-frame buffer ``δ = v_m + v_c,max`` (commanded robot
speed plus the fastest obstacle speed, [px/frame]).  Phantom walls become the paper's grid of
g×g cells over the wall band ("boundary safety zone ... grid of width 30 px"), each with
``r_cell = ½·√2·g + R`` (cf. :mod:`backend.vision.cells`).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from hardware.sim.world import WorldSnapshot
from planners.navigation.types import NavObservation
from planners.types import FloatArray


def wall_cells(wall: NDArray[np.uint8] | None, g: int) -> FloatArray:
    """Centres (K, 2) [px] of the g×g grid cells holding any wall pixel."""
    if wall is None or g <= 0:
        return np.zeros((0, 2))
    h, w = wall.shape
    rows, cols = -(-h // g), -(-w // g)
    canvas = np.zeros((rows * g, cols * g), dtype=bool)
    canvas[:h, :w] = wall > 0
    occupied = canvas.reshape(rows, g, cols, g).any(axis=(1, 3))
    r, c = np.nonzero(occupied)
    half = (g - 1) / 2.0
    return np.stack([c * g + half, r * g + half], axis=1).astype(np.float64)


class OracleObserver:
    """Turns world snapshots into :class:`NavObservation`; wall cells are computed once."""

    def __init__(self, snap: WorldSnapshot, wall_grid: int = 30) -> None:
        self.cells = wall_cells(snap.wall, wall_grid)
        self.cell_radius = 0.5 * math.sqrt(2.0) * wall_grid + snap.robot_radius
        self.bounds = np.array(snap.size, dtype=np.float64)
        self.cell_body = np.full(len(self.cells), 0.5 * wall_grid + snap.robot_radius)

    def buffer(self, snap: WorldSnapshot, robot_speed: float) -> float:
        """δ = v_m + v_c,max [px]."""
        vel = snap.obstacle_vel
        v_c_max = float(np.hypot(vel[:, 0], vel[:, 1]).max()) if len(vel) else 0.0
        return robot_speed + v_c_max

    def observe(self, snap: WorldSnapshot, robot_speed: float) -> NavObservation:
        """True state → observation (obstacles first, then wall cells with zero velocity)."""
        delta = self.buffer(snap, robot_speed)
        radii = snap.obstacle_radius + snap.robot_radius + delta
        n_cells = len(self.cells)
        centers = np.vstack([snap.obstacle_pos.reshape(-1, 2), self.cells])
        all_radii = np.concatenate([radii, np.full(n_cells, self.cell_radius)])
        vel = np.vstack([snap.obstacle_vel.reshape(-1, 2), np.zeros((n_cells, 2))])
        return NavObservation(
            snap.robot_pos.astype(np.float64),
            float(robot_speed),
            snap.robot_vel.astype(np.float64),
            centers,
            all_radii,
            vel,
            self.bounds,
            np.concatenate([snap.obstacle_radius + snap.robot_radius, self.cell_body]),
            float(snap.robot_radius),
        )


def physical_clearance(snap: WorldSnapshot) -> float:
    """min_i ‖m − c_i‖ − r_i − R [px] against the obstacles (< 0 means overlap)."""
    if len(snap.obstacle_pos) == 0:
        return math.inf
    d = np.linalg.norm(snap.obstacle_pos - snap.robot_pos[None, :], axis=1)
    return float((d - snap.obstacle_radius - snap.robot_radius).min())
