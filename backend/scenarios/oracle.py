"""Oracle mode: the navigator's observation built from the world's *true* state (no vision).

Safety radii follow the paper's simulation (RL-controller section, "Simulation environment"):
``r_i^sim = r_i + R + δ`` with the one-frame buffer ``δ = v_m + v_c,max`` (commanded robot
speed plus the fastest obstacle speed, [px/frame]).  The fastest speed bounds how far a cell
can move in a frame; a static cell (pinned, :attr:`hardware.sim.disks.Disks.static`) does not
move, so its buffer is the robot's own step, ``δ = v_m``.

Phantom walls become the paper's grid of g×g cells over the wall band ("boundary safety zone
... grid of width 30 px"), each zone the circle around its cell's own wall pixels
(:func:`wall_zones`): ``½·√2·g + R`` for a full cell, as the paper's (cf.
:mod:`backend.vision.cells`), less where the wall only clips the cell.  The paper's circle
around a clipped cell reaches up to √2·g + R into the lumen (50 px at g = 30, R = 8) where the
wall is only R away; in two of 20 held-out vascular-phantom seeds that, with a cell in the
lower branch, closed its lumen for good.

A rectangle (Fig. S9B) gets the safety zone the camera pipeline gives the blob it segments
(:func:`rect_zones`, :func:`backend.loop.pipeline.observation`), with the contact radius (the
veto's) of the true shape: the paper's Eq. 2 circle from its bounding box's diagonal d,
r = max(½·d, c + δ) + R with contact radius c + R, c = max(½·d/√2, the rectangle's
circumradius); or, when the pipeline would discretise it (elongated, large or at the frame
border, :class:`backend.vision.config.CellConfig`), the g×g cells holding its outline, each
r_cell = ½·√2·g + R, which is also its contact radius: the outline may cross a cell anywhere
up to its corners.  The pipeline's contact radii, ½·d/√2 + R for a blob and ½·g + R for a
cell, fall short of a tilted or elongated rectangle by up to 16 px and of a cell's corner by
0.21·g.  Collisions are the world's, against the true rectangle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from backend.vision.config import CellConfig
from hardware.sim.rects import Rects, signed_distance
from hardware.sim.world import WorldSnapshot
from planners.navigation.types import NavObservation
from planners.types import FloatArray

_SQRT2 = math.sqrt(2.0)


@dataclass(frozen=True, slots=True)
class Zones:
    """Safety zones of one kind of obstacle: centres (K, 2) [px], safety and contact radii
    (K,) [px], velocities (K, 2) [px/frame]."""

    centers: FloatArray
    radii: FloatArray
    body: FloatArray
    vel: FloatArray

    @classmethod
    def empty(cls) -> Zones:
        return cls(np.zeros((0, 2)), np.zeros(0), np.zeros(0), np.zeros((0, 2)))


def wall_zones(
    wall: NDArray[np.uint8] | None, g: int, robot_radius: float, *, paper: bool = False
) -> Zones:
    """Safety zones of the g×g grid cells holding any wall pixel [px], each the circle around
    the bounding box of its own wall pixels: centre the box's centre, radius its half-diagonal
    plus a pixel's (½·√2) plus R, which is also the contact radius (every wall pixel of the cell
    lies inside it).  A full cell gets the paper's ½·√2·g + R; a cell the wall only crosses a
    corner of gets a smaller circle, where the paper's would reach √2·g + R into the lumen.
    ``paper``: the paper's circles, ½·√2·g + R around every cell's centre (contact ½·g + R)."""
    if wall is None or g <= 0:
        return Zones.empty()
    h, w = wall.shape
    rows, cols = -(-h // g), -(-w // g)
    canvas = np.zeros((rows * g, cols * g), dtype=bool)
    canvas[:h, :w] = wall > 0
    blocks: NDArray[np.bool_] = canvas.reshape(rows, g, cols, g)
    in_col = np.any(blocks, axis=1)  # (rows, cols, g): a wall pixel in that column of the cell
    r, c = np.nonzero(np.any(in_col, axis=2))
    if paper:
        centers = np.stack([c * g, r * g], axis=1) + (g - 1) / 2.0
        radii = np.full(len(r), 0.5 * _SQRT2 * g + robot_radius)
        body = np.full(len(r), 0.5 * g + robot_radius)
    else:
        in_row = np.transpose(np.any(blocks, axis=3), (0, 2, 1))  # (rows, cols, g): in that row
        xs, ys = in_col[r, c], in_row[r, c]
        x0, x1 = xs.argmax(axis=1), g - 1 - xs[:, ::-1].argmax(axis=1)
        y0, y1 = ys.argmax(axis=1), g - 1 - ys[:, ::-1].argmax(axis=1)
        centers = np.stack([c * g + 0.5 * (x0 + x1), r * g + 0.5 * (y0 + y1)], axis=1)
        radii = 0.5 * np.hypot(x1 - x0, y1 - y0) + 0.5 * _SQRT2 + robot_radius
        body = radii.copy()
    return Zones(centers.astype(np.float64), radii, body, np.zeros((len(r), 2)))


def discretised(rects: Rects, size: tuple[int, int], cfg: CellConfig) -> NDArray[np.bool_]:
    """Which rectangles the pipeline's blob of them would turn into cells
    (:func:`backend.vision.cells.select_for_cells`): elongated bounding box, large area, or
    touching the frame border."""
    ext = rects.extent
    aspect = ext.max(axis=1) / np.maximum(ext.min(axis=1), 0.5)
    pick = np.zeros(rects.n, np.bool_)
    if cfg.elongated:
        pick |= aspect >= cfg.min_aspect
    if cfg.large:
        pick |= 4.0 * rects.half[:, 0] * rects.half[:, 1] >= cfg.min_area
    if cfg.border:
        lo, hi = rects.pos - ext, rects.pos + ext
        pick |= (lo <= 0.0).any(axis=1) | (hi >= np.asarray(size, float) - 1.0).any(axis=1)
    return pick


def outline_cells(corners: FloatArray, g: int) -> FloatArray:
    """Centres (K, 2) [px] of the g×g cells, anchored at the bounding-box corner of the
    rectangle with ``corners`` (4, 2) [px], that hold a pixel of its outline
    (:func:`backend.vision.cells.discretise`)."""
    edges = np.roll(corners, -1, axis=0) - corners
    pts = [corners[i] + np.linspace(0.0, 1.0, max(2, int(np.hypot(*edges[i])) + 2))[:, None]
           * edges[i] for i in range(4)]  # fmt: skip
    outline = np.floor(np.concatenate(pts))
    origin = outline.min(axis=0)
    occupied = np.unique(((outline - origin) // g).astype(np.int64), axis=0)
    return origin + occupied * g + (g - 1) / 2.0


def rect_zones(
    rects: Rects, robot_radius: float, delta: float, size: tuple[int, int], cfg: CellConfig
) -> Zones:
    """The safety zones of the rectangles, as the pipeline gives their blobs (module
    docstring); ``delta`` the one-frame buffer δ [px]."""
    if rects.n == 0:
        return Zones.empty()
    split = discretised(rects, size, cfg)
    corners = rects.corners()
    ext = rects.extent
    half_d = np.hypot(ext[:, 0], ext[:, 1])  # ½·d, the bounding box's half-diagonal
    reach = rects.circumradius
    centers, radii, body, vel = [], [], [], []
    for k in range(rects.n):
        if split[k]:
            cells = outline_cells(corners[k], cfg.g)
            n = len(cells)
            r_cell = np.full(n, 0.5 * _SQRT2 * cfg.g + robot_radius)
            centers.append(cells)
            radii.append(r_cell)
            body.append(r_cell)  # the outline may reach the cell's corners
            vel.append(np.tile(rects.vel[k], (n, 1)))
        else:
            contact = max(half_d[k] / _SQRT2, reach[k]) + robot_radius
            centers.append(rects.pos[k : k + 1])
            radii.append(np.array([max(half_d[k] + robot_radius, contact + delta)]))
            body.append(np.array([contact]))
            vel.append(rects.vel[k : k + 1])
    return Zones(np.concatenate(centers), np.concatenate(radii), np.concatenate(body),
                 np.concatenate(vel))  # fmt: skip


class OracleObserver:
    """Turns world snapshots into :class:`NavObservation`; wall cells are computed once.
    ``paper``: the paper's zones, every wall cell's ``½·√2·g + R`` around its centre and every
    cell's buffer ``v_m + v_c,max`` (``parkour sim --paper``)."""

    def __init__(
        self,
        snap: WorldSnapshot,
        wall_grid: int = 30,
        rect_cells: CellConfig | None = None,
        *,
        paper: bool = False,
    ) -> None:
        self.rect_cells = rect_cells or CellConfig()  # the pipeline's, for rectangles
        self.paper = paper
        self.walls = wall_zones(snap.wall, wall_grid, snap.robot_radius, paper=paper)
        self.bounds = np.array(snap.size, dtype=np.float64)

    def buffer(self, snap: WorldSnapshot, robot_speed: float) -> float:
        """δ = v_m + v_c,max [px] (v_c,max over the disks and the rectangles with one round
        zone, as the pipeline's :func:`backend.loop.pipeline._fastest`)."""
        vel = snap.obstacle_vel
        rects = snap.rects
        if rects.n:
            vel = np.vstack([vel, rects.vel[~discretised(rects, snap.size, self.rect_cells)]])
        v_c_max = float(np.hypot(vel[:, 0], vel[:, 1]).max()) if len(vel) else 0.0
        return robot_speed + v_c_max

    def observe(self, snap: WorldSnapshot, robot_speed: float) -> NavObservation:
        """True state → observation (obstacles first, then wall cells with zero velocity)."""
        delta = self.buffer(snap, robot_speed)
        own = delta if self.paper else np.where(snap.obstacle_static, float(robot_speed), delta)
        radii = snap.obstacle_radius + snap.robot_radius + own
        body = snap.obstacle_radius + snap.robot_radius
        centers, vel = snap.obstacle_pos.reshape(-1, 2), snap.obstacle_vel.reshape(-1, 2)
        if snap.rects.n:
            z = rect_zones(snap.rects, snap.robot_radius, delta, snap.size, self.rect_cells)
            centers, vel = np.vstack([centers, z.centers]), np.vstack([vel, z.vel])
            radii, body = np.concatenate([radii, z.radii]), np.concatenate([body, z.body])
        return NavObservation(
            snap.robot_pos.astype(np.float64),
            float(robot_speed),
            snap.robot_vel.astype(np.float64),
            np.vstack([centers, self.walls.centers]),
            np.concatenate([radii, self.walls.radii]),
            np.vstack([vel, self.walls.vel]),
            self.bounds,
            np.concatenate([body, self.walls.body]),
            float(snap.robot_radius),
        )


def physical_clearance(snap: WorldSnapshot) -> float:
    """min_i ‖m − c_i‖ − r_i − R [px] against the obstacles, and the true signed distance to
    each rectangle minus R (< 0 means overlap)."""
    gap = math.inf
    if len(snap.obstacle_pos):
        d = np.linalg.norm(snap.obstacle_pos - snap.robot_pos[None, :], axis=1)
        gap = float((d - snap.obstacle_radius - snap.robot_radius).min())
    if snap.rects.n:
        sd = signed_distance(snap.robot_pos, snap.rects)[0]
        gap = min(gap, float(sd.min()) - snap.robot_radius)
    return gap
