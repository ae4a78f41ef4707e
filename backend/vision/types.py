"""Typed per-frame perception result consumed by the navigator (ARCHITECTURE.md data flow).

Units: positions, sizes and radii [px] in image coordinates (x right, y down), velocities
[px/frame], timings [ms].  ``um_per_px`` converts to micrometres for display only.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np
from numpy.typing import NDArray

from planners.types import Problem

FloatArray = NDArray[np.float64]


class VisionError(ValueError):
    """Bad input to perception (unusable image, click outside the frame or on nothing)."""


class RobotState(StrEnum):
    """Microrobot tracking state; ``LOST`` is the loop's cue to switch the coils off."""

    UNSELECTED = "unselected"
    TRACKING = "tracking"
    LOST = "lost"


@dataclass(frozen=True, slots=True)
class RobotEstimate:
    """The tracked microrobot.

    ``position``/``velocity`` come from the constant-velocity α–β filter [px], [px/frame];
    ``window_velocity``/``window_speed`` are the least-squares velocity and its norm over the
    last ≤15 measured frames [px/frame] (the paper's sliding-window speed).
    ``measured`` is False while the filter coasts on its prediction (``missed`` frames so far).
    ``radius`` is the measured microrobot radius R [px].
    """

    state: RobotState
    position: tuple[float, float] | None = None
    velocity: tuple[float, float] = (0.0, 0.0)
    window_velocity: tuple[float, float] = (0.0, 0.0)
    window_speed: float = 0.0
    radius: float = 0.0
    measured: bool = False
    missed: int = 0

    @property
    def heading(self) -> float | None:
        """Direction of motion [rad] (atan2 of velocity), None when at rest."""
        vx, vy = self.velocity
        return None if vx == 0.0 and vy == 0.0 else float(np.arctan2(vy, vx))


@dataclass(frozen=True, slots=True)
class Obstacle:
    """One detected obstacle (paper Eqs. 1–2 and the noncircular-obstacle paragraph).

    ``bbox`` is (x, y, w, h) [px] at full resolution; ``center`` the box centre c_i;
    ``diameter`` d_i = √(w²+h²); ``radius`` the safety radius r_i = ½·d_i + R + δ_i.
    ``cells`` (K, 2) are g×g grid-cell centres when the contour was discretised, each with
    safety radius ``cell_radius`` = ½·√2·g + R + δ_i, and ``cell_groups`` (K,) the label of
    the connected sub-contour each cell belongs to.  ``velocity`` [px/frame].
    """

    id: int
    center: tuple[float, float]
    bbox: tuple[int, int, int, int]
    diameter: float
    radius: float
    velocity: tuple[float, float] = (0.0, 0.0)
    area: float = 0.0
    inflation: float = 0.0
    touches_border: bool = False
    cells: FloatArray = field(default_factory=lambda: np.zeros((0, 2)))
    cell_groups: NDArray[np.int32] = field(default_factory=lambda: np.zeros(0, np.int32))
    cell_radius: float = 0.0

    @property
    def discretised(self) -> bool:
        return self.cells.shape[0] > 0


@dataclass(frozen=True, slots=True)
class Perception:
    """Everything perception extracted from one frame.

    ``timings`` maps stage name → wall time [ms] (``gray``, ``mask``, ``robot``,
    ``contours``, ``cells``, ``track``, ``total``).
    """

    seq: int
    t_capture: float
    shape: tuple[int, int]
    robot: RobotEstimate
    obstacles: tuple[Obstacle, ...]
    timings: dict[str, float]
    um_per_px: float | None = None

    def safety_circles(self) -> tuple[FloatArray, FloatArray]:
        """Centres (N, 2) and safety radii (N,) for a planner ``Problem`` [px].

        A discretised obstacle contributes one circle per grid cell, others one circle each.
        """
        centres: list[FloatArray] = []
        radii: list[FloatArray] = []
        for ob in self.obstacles:
            if ob.discretised:
                centres.append(ob.cells)
                radii.append(np.full(ob.cells.shape[0], ob.cell_radius))
            else:
                centres.append(np.array([ob.center], dtype=np.float64))
                radii.append(np.array([ob.radius]))
        if not centres:
            return np.zeros((0, 2)), np.zeros(0)
        return np.concatenate(centres), np.concatenate(radii)

    def to_problem(self, goal: object, via: object = ()) -> Problem:
        """A planning :class:`~planners.types.Problem` from the robot to ``goal`` [px] through
        operator waypoints ``via``, bounded by the frame.  Needs a tracked robot."""
        if self.robot.state is not RobotState.TRACKING or self.robot.position is None:
            raise VisionError(f"no tracked robot to plan from (state {self.robot.state})")
        centres, radii = self.safety_circles()
        bounds = (self.shape[1], self.shape[0])
        return Problem.create(self.robot.position, goal, centres, radii, bounds, via)

    def to_json(self) -> dict[str, object]:
        """A JSON-serialisable summary (``parkour detect --json``)."""
        r = self.robot
        return {
            "seq": self.seq,
            "shape": list(self.shape),
            "um_per_px": self.um_per_px,
            "robot": {
                "state": str(r.state),
                "position": None if r.position is None else list(r.position),
                "velocity": list(r.velocity),
                "window_velocity": list(r.window_velocity),
                "window_speed": r.window_speed,
                "radius": r.radius,
                "measured": r.measured,
            },
            "obstacles": [_obstacle_json(ob) for ob in self.obstacles],
            "timings_ms": {k: round(v, 4) for k, v in self.timings.items()},
        }


def _obstacle_json(ob: Obstacle) -> dict[str, object]:
    return {
        "id": ob.id,
        "center": [round(ob.center[0], 2), round(ob.center[1], 2)],
        "bbox": list(ob.bbox),
        "diameter": round(ob.diameter, 3),
        "radius": round(ob.radius, 3),
        "velocity": [round(ob.velocity[0], 4), round(ob.velocity[1], 4)],
        "area": ob.area,
        "touches_border": ob.touches_border,
        "cells": np.round(ob.cells, 2).tolist(),
        "cell_groups": ob.cell_groups.tolist(),
        "cell_radius": round(ob.cell_radius, 3),
    }


def um_per_px(pixel_size_um: float, magnification: float, binning: int = 1) -> float:
    """Object-plane scale [µm/px] = camera pixel pitch × binning / objective magnification.

    E.g. the FLIR BFS-U3-50S5C (3.45 µm pixels) behind the paper's 4× objective: 0.8625.
    """
    if pixel_size_um <= 0 or magnification <= 0 or binning < 1:
        raise VisionError("pixel size and magnification must be positive, binning ≥ 1")
    return pixel_size_um * binning / magnification
