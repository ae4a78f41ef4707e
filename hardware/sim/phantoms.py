"""Vessel phantoms: wall masks, centrelines and wall contact (paper Fig. 6F, Figs. S5D/S7C–E).

A phantom is a lumen (where fluid, cells and the robot live) bounded by a wall band.  The
renderer draws the wall band dark, so the perception pipeline thresholds it like any other
dark object and turns it into boundary safety zones (the paper's grid of width g).
Coordinates are image pixels (x right, y down); flow runs from the inlet at the left edge
towards the right edge.

Built-in phantoms (:data:`PHANTOMS`): ``straight`` channel, ``bifurcation`` (one parent, two
daughters to the right, flux conserved), ``curved`` (one sinusoidal vessel) and ``maze``
(corridors with dead ends, for static scenes without flow).

:class:`WallContact` keeps discs inside the lumen using a signed distance field
(positive inside the lumen) and its gradient; contact pushes the disc back along the
wall normal and removes (robot) or reflects (cells) the inward velocity component.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import cached_property

import cv2
import numpy as np
from numpy.typing import NDArray

from hardware.sim.flow import CentrelineFlow

FloatArray = NDArray[np.float64]
U8 = NDArray[np.uint8]

__all__ = [
    "PHANTOMS",
    "Branch",
    "Phantom",
    "WallContact",
    "bifurcation",
    "curved",
    "maze",
    "straight",
]

_PAD = 64  # [px] border padding so open vessel ends are not mistaken for walls


@dataclass(frozen=True)
class Branch:
    """One vessel segment: centreline polyline [px] (in flow order), half-width [px], and its
    mean flow speed relative to the inlet's (1.0 for the parent)."""

    points: Sequence[tuple[float, float]]
    half_width: float
    relative_speed: float = 1.0


@dataclass(frozen=True)
class Phantom:
    """A vessel phantom of ``size`` (W, H) [px] built from :class:`Branch` es."""

    name: str
    size: tuple[int, int]
    branches: tuple[Branch, ...]
    wall_px: int = 14
    samples: FloatArray = field(init=False, repr=False)
    tangents: FloatArray = field(init=False, repr=False)
    half_width: FloatArray = field(init=False, repr=False)
    relative_speed: FloatArray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        parts = [_sample_branch(b) for b in self.branches]
        object.__setattr__(self, "samples", np.concatenate([p[0] for p in parts]))
        object.__setattr__(self, "tangents", np.concatenate([p[1] for p in parts]))
        hw = [np.full(len(p[0]), b.half_width) for p, b in zip(parts, self.branches, strict=True)]
        sp = [
            np.full(len(p[0]), b.relative_speed) for p, b in zip(parts, self.branches, strict=True)
        ]
        object.__setattr__(self, "half_width", np.concatenate(hw))
        object.__setattr__(self, "relative_speed", np.concatenate(sp))

    @cached_property
    def lumen(self) -> U8:
        """(H, W) uint8, 255 inside the vessel."""
        w, h = self.size
        img = np.zeros((h, w), np.uint8)
        for (x, y), r in zip(self.samples, self.half_width, strict=True):
            cv2.circle(img, (round(x), round(y)), round(r), 255, -1, lineType=cv2.LINE_8)
        return img

    @cached_property
    def wall(self) -> U8:
        """(H, W) uint8, 255 on the wall band of width ``wall_px`` around the lumen."""
        k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * self.wall_px + 1,) * 2)
        grown = cv2.dilate(self.lumen, k)
        return np.asarray(cv2.subtract(grown, self.lumen), dtype=np.uint8)

    @cached_property
    def contact(self) -> WallContact:
        return WallContact.from_lumen(self.lumen)

    def flow(self, mean_speed: float) -> CentrelineFlow:
        """Centreline flow with inlet mean speed ``mean_speed`` [px/frame] (see :mod:`.flow`)."""
        return CentrelineFlow(
            self.samples, self.tangents, self.half_width, self.relative_speed * mean_speed
        )

    def inlet_points(self, margin: float = 3.0) -> FloatArray:
        """Centreline-normal cross-section at the first branch's start: where cells enter."""
        b = self.branches[0]
        (x0, y0), (x1, y1) = b.points[0], b.points[1]
        t = np.array([x1 - x0, y1 - y0], float)
        t /= np.linalg.norm(t)
        s = np.linspace(-b.half_width + margin, b.half_width - margin, 64)
        return np.array([x0, y0]) + s[:, None] * np.array([-t[1], t[0]])[None, :]


@dataclass(frozen=True)
class WallContact:
    """Signed distance to the wall [px] (positive in the lumen) and its unit gradient."""

    sdf: NDArray[np.float32]
    normal: NDArray[np.float32]  # (H, W, 2): unit vector pointing into the lumen

    @classmethod
    def from_lumen(cls, lumen: U8) -> WallContact:
        padded = cv2.copyMakeBorder(lumen, _PAD, _PAD, _PAD, _PAD, cv2.BORDER_REPLICATE)
        inside = cv2.distanceTransform(padded, cv2.DIST_L2, 5)
        outside = cv2.distanceTransform(cv2.bitwise_not(padded), cv2.DIST_L2, 5)
        sdf = (inside - outside)[_PAD:-_PAD, _PAD:-_PAD].astype(np.float32)
        gy, gx = np.gradient(sdf)
        norm = np.maximum(np.hypot(gx, gy), 1e-6)
        return cls(sdf, np.stack([gx / norm, gy / norm], axis=-1).astype(np.float32))

    def distance(self, points: FloatArray) -> FloatArray:
        """Signed distance [px] of each point to the wall (nearest-pixel lookup)."""
        ix, iy = self._index(points)
        return self.sdf[iy, ix].astype(np.float64)

    def resolve(self, pos: FloatArray, vel: FloatArray, radius: FloatArray, bounce: bool) -> int:
        """Push discs whose centre is closer than ``radius`` to the wall back into the lumen.

        The inward normal velocity is reflected (``bounce``) or removed.  Returns the number
        of discs in contact.  Modifies ``pos`` and ``vel`` in place.
        """
        ix, iy = self._index(pos)
        depth = radius - self.sdf[iy, ix]
        hit = depth > 0.0
        if not np.any(hit):
            return 0
        n = self.normal[iy[hit], ix[hit]].astype(np.float64)
        pos[hit] += n * depth[hit, None]
        vn = np.einsum("kd,kd->k", vel[hit], n)
        inward = np.minimum(vn, 0.0)
        vel[hit] -= (2.0 if bounce else 1.0) * inward[:, None] * n
        return int(hit.sum())

    def _index(self, points: FloatArray) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
        p = np.atleast_2d(points)
        h, w = self.sdf.shape
        ix = np.clip(np.rint(p[:, 0]).astype(np.intp), 0, w - 1)
        iy = np.clip(np.rint(p[:, 1]).astype(np.intp), 0, h - 1)
        return ix, iy


def _sample_branch(b: Branch, step: float = 1.0) -> tuple[FloatArray, FloatArray]:
    """Resample a polyline every ``step`` px; return points and unit tangents."""
    pts = np.asarray(b.points, float)
    seg = np.diff(pts, axis=0)
    length = np.linalg.norm(seg, axis=1)
    s = np.concatenate([[0.0], np.cumsum(length)])
    q = np.arange(0.0, s[-1] + 1e-9, step)
    xy = np.stack([np.interp(q, s, pts[:, 0]), np.interp(q, s, pts[:, 1])], axis=1)
    k = np.clip(np.searchsorted(s, q, side="right") - 1, 0, len(seg) - 1)
    return xy, seg[k] / length[k, None]


def straight(size: tuple[int, int] = (1200, 600), half_width: float = 110.0) -> Phantom:
    """Horizontal straight channel through the image centre."""
    w, h = size
    return Phantom("straight", size, (Branch([(0, h / 2), (w - 1, h / 2)], half_width),))


def bifurcation(size: tuple[int, int] = (1200, 800), parent_hw: float = 90.0) -> Phantom:
    """Parent vessel from the left edge splitting into two daughters towards the right edge."""
    w, h = size
    daughter_hw = 0.75 * parent_hw
    rel = parent_hw / (2.0 * daughter_hw)  # flux conservation (2D): ū_d = ū_p w_p / (2 w_d)
    fork = (0.42 * w, h / 2)
    up = [fork, (0.62 * w, 0.28 * h), (w - 1, 0.22 * h)]
    down = [fork, (0.62 * w, 0.72 * h), (w - 1, 0.78 * h)]
    return Phantom(
        "bifurcation",
        size,
        (
            Branch([(0, h / 2), fork], parent_hw),
            Branch(up, daughter_hw, rel),
            Branch(down, daughter_hw, rel),
        ),
    )


def curved(size: tuple[int, int] = (1200, 800), half_width: float = 90.0) -> Phantom:
    """One vessel following one sine period of amplitude 0.25 H across the image."""
    w, h = size
    x = np.linspace(0.0, w - 1, 121)
    y = h / 2 + 0.25 * h * np.sin(2 * np.pi * x / w)
    return Phantom("curved", size, (Branch(list(zip(x, y, strict=True)), half_width),))


def maze(size: tuple[int, int] = (1400, 1000), half_width: float = 70.0) -> Phantom:
    """Paper Fig. S5E: a maze of corridors — a serpentine from the upper-left to the
    lower-right corner with three dead ends that a straight-line heading runs into."""
    w, h = size
    x0, x1 = 0.08 * w, 0.92 * w
    rows = (0.14 * h, 0.5 * h, 0.86 * h)
    serpentine = [(x0, rows[0]), (x1, rows[0]), (x1, rows[1]), (x0, rows[1]), (x0, rows[2]),
                  (x1, rows[2])]  # fmt: skip
    stub = 0.08 * h  # dead-end length [px], well short of the next corridor
    dead_ends = (
        Branch([(0.5 * w, rows[0]), (0.5 * w, rows[0] + stub)], half_width),
        Branch([(0.3 * w, rows[1]), (0.3 * w, rows[1] - stub)], half_width),
        Branch([(0.7 * w, rows[2]), (0.7 * w, rows[2] - stub)], half_width),
    )
    return Phantom("maze", size, (Branch(serpentine, half_width), *dead_ends))


PHANTOMS: dict[str, Callable[[], Phantom]] = {
    "straight": straight,
    "bifurcation": bifurcation,
    "curved": curved,
    "maze": maze,
}
