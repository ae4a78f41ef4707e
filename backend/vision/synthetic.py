"""Synthetic bright-field microscope frames with known truth (tests and ``bench vision``).

Cells are dark ellipses with a bright phase halo, the vessel wall a dark curved band that
spans the frame, and the microrobot a dark Janus bead whose black Ni cap turns as it rolls.
Shapes are drawn with sub-pixel OpenCV anti-aliasing, then blurred and given seeded
Gaussian noise.  Positions [px], velocities [px/frame], gray levels [0–255].
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np
from numpy.typing import NDArray

SHIFT = 4  # fixed-point bits for sub-pixel drawing
ONE = 1 << SHIFT
BACKGROUND, CELL, HALO, WALL, BEAD, CAP = 200, 95, 240, 75, 45, 15


@dataclass(frozen=True, slots=True)
class Ellipse:
    """A cell: centre at frame 0, semi-axes (a, b), angle [deg], velocity [px/frame]."""

    center: tuple[float, float]
    axes: tuple[float, float]
    angle: float = 0.0
    velocity: tuple[float, float] = (0.0, 0.0)

    def at(self, t: int) -> tuple[float, float]:
        return (self.center[0] + self.velocity[0] * t, self.center[1] + self.velocity[1] * t)

    def half_extent(self) -> tuple[float, float]:
        """Half width and height of the axis-aligned box [px]."""
        a, b = self.axes
        th = math.radians(self.angle)
        hw = math.sqrt((a * math.cos(th)) ** 2 + (b * math.sin(th)) ** 2)
        hh = math.sqrt((a * math.sin(th)) ** 2 + (b * math.cos(th)) ** 2)
        return hw, hh


@dataclass(frozen=True, slots=True)
class Wall:
    """A curved band y = y0 + amp·sin(2πx/period) of ``thickness`` [px] across the frame."""

    y0: float
    amp: float
    period: float
    thickness: int

    def polyline(self, width: int) -> NDArray[np.int32]:
        x = np.arange(-20, width + 21, 4, dtype=np.float64)
        y = self.y0 + self.amp * np.sin(2 * np.pi * x / self.period)
        return np.round(np.stack([x, y], axis=1) * ONE).astype(np.int32)


@dataclass(frozen=True, slots=True)
class Scene:
    """A synthetic field of view; ``robot`` is an Ellipse with equal axes (or None)."""

    width: int
    height: int
    cells: tuple[Ellipse, ...] = ()
    robot: Ellipse | None = None
    wall: Wall | None = None
    noise: float = 4.0
    blur: float = 1.0
    seed: int = 0
    halo: bool = True  # without halos, touching objects merge into one blob


@dataclass(frozen=True, slots=True)
class Truth:
    """Ground truth of one rendered frame."""

    centers: NDArray[np.float64]  # (N, 2) cell centres
    half_extents: NDArray[np.float64]  # (N, 2) box half width/height
    velocities: NDArray[np.float64]  # (N, 2)
    robot: tuple[float, float] | None
    wall_mask: NDArray[np.bool_] | None = field(default=None)


class Renderer:
    """Renders frames of a :class:`Scene`; the noise field is drawn once per renderer."""

    def __init__(self, scene: Scene) -> None:
        self.scene = scene
        rng = np.random.default_rng(scene.seed)
        pad = 16
        self._noise = rng.normal(0.0, scene.noise, (scene.height + pad, scene.width + pad))
        self._noise = self._noise.astype(np.int16)
        self._rng = rng

    def frame(self, t: int = 0) -> tuple[NDArray[np.uint8], Truth]:
        """BGR uint8 image and truth at frame ``t``."""
        sc = self.scene
        img = np.full((sc.height, sc.width), BACKGROUND, np.uint8)
        wall_mask = None
        if sc.wall is not None:
            wall_mask = self._draw_wall(img, sc.wall)
        for cell in sc.cells:
            _draw_cell(img, cell, t, sc.halo)
        if sc.robot is not None:
            _draw_robot(img, sc.robot, t, sc.halo)
        if sc.blur > 0:
            img = np.asarray(cv2.GaussianBlur(img, (0, 0), sc.blur), np.uint8)
        dy, dx = (int(v) for v in self._rng.integers(0, 16, 2))
        noisy = img.astype(np.int16) + self._noise[dy : dy + sc.height, dx : dx + sc.width]
        gray = np.clip(noisy, 0, 255).astype(np.uint8)
        bgr = np.asarray(cv2.cvtColor(gray, cv2.COLOR_GRAY2BGR), np.uint8)
        return bgr, self._truth(t, wall_mask)

    def _draw_wall(self, img: NDArray[np.uint8], wall: Wall) -> NDArray[np.bool_]:
        pts = wall.polyline(self.scene.width)
        cv2.polylines(img, [pts], False, WALL, wall.thickness, cv2.LINE_AA, SHIFT)
        mask = np.zeros_like(img)
        cv2.polylines(mask, [pts], False, 1, wall.thickness, cv2.LINE_8, SHIFT)
        return mask.astype(np.bool_)

    def _truth(self, t: int, wall_mask: NDArray[np.bool_] | None) -> Truth:
        cells = self.scene.cells
        centers = np.array([c.at(t) for c in cells], dtype=np.float64).reshape(-1, 2)
        ext = np.array([c.half_extent() for c in cells], dtype=np.float64).reshape(-1, 2)
        vel = np.array([c.velocity for c in cells], dtype=np.float64).reshape(-1, 2)
        robot = None if self.scene.robot is None else self.scene.robot.at(t)
        return Truth(centers, ext, vel, robot, wall_mask)


def _fixed(p: tuple[float, float]) -> tuple[int, int]:
    return (round(p[0] * ONE), round(p[1] * ONE))


def _draw_cell(img: NDArray[np.uint8], cell: Ellipse, t: int, halo: bool) -> None:
    c = _fixed(cell.at(t))
    a, b = cell.axes
    if halo:
        ring = (round((a + 2.0) * ONE), round((b + 2.0) * ONE))
        cv2.ellipse(img, c, ring, cell.angle, 0, 360, HALO, 3, cv2.LINE_AA, SHIFT)
    body = (round((a - 0.5) * ONE), round((b - 0.5) * ONE))
    cv2.ellipse(img, c, body, cell.angle, 0, 360, CELL, cv2.FILLED, cv2.LINE_AA, SHIFT)


def _draw_robot(img: NDArray[np.uint8], robot: Ellipse, t: int, halo: bool) -> None:
    """A Janus bead: dark disk of radius a, its black Ni half-cap rotating with rolling."""
    c = _fixed(robot.at(t))
    r = robot.axes[0]
    if halo:
        ring = (round((r + 2.0) * ONE),) * 2
        cv2.ellipse(img, c, ring, 0, 0, 360, HALO, 3, cv2.LINE_AA, SHIFT)
    axes = (round((r - 0.5) * ONE),) * 2
    cv2.ellipse(img, c, axes, 0, 0, 360, BEAD, cv2.FILLED, cv2.LINE_AA, SHIFT)
    speed = math.hypot(*robot.velocity)
    phase = math.degrees(speed * t / max(r, 1.0))
    cv2.ellipse(img, c, axes, phase, 0, 180, CAP, cv2.FILLED, cv2.LINE_AA, SHIFT)


def random_scene(
    width: int, height: int, n_cells: int, seed: int, wall: bool = True, speed: float = 2.0
) -> Scene:
    """~``n_cells`` non-overlapping cells (radius 10–22 px) moving at up to ``speed`` px/frame,
    a wall along the top of the frame and a robot near the middle."""
    rng = np.random.default_rng(seed)
    w = (
        Wall(y0=0.08 * height, amp=0.04 * height, period=0.8 * width, thickness=28)
        if wall
        else None
    )
    cells: list[Ellipse] = []
    tries = 0
    while len(cells) < n_cells and tries < 50 * n_cells:
        tries += 1
        a = float(rng.uniform(10, 22))
        b = float(a * rng.uniform(0.6, 1.0))
        cx, cy = float(rng.uniform(a, width - a)), float(rng.uniform(0.2 * height, height - a))
        if any(math.hypot(cx - o.center[0], cy - o.center[1]) < a + o.axes[0] + 12 for o in cells):
            continue
        v = rng.uniform(-speed, speed, 2)
        cells.append(
            Ellipse((cx, cy), (a, b), float(rng.uniform(0, 180)), (float(v[0]), float(v[1])))
        )
    robot = Ellipse((0.5 * width + 37.3, 0.55 * height + 11.6), (12.0, 12.0), 0.0, (1.0, 0.5))
    return Scene(width, height, tuple(cells), robot, w, seed=seed)
