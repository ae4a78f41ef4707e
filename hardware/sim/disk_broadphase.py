"""Broad phase and wall bookkeeping for :mod:`hardware.sim.disks` (pure numpy, no I/O).

``step_disks`` tests every pair of disks for overlap each substep.  :class:`PairCache` keeps,
across calls, the few pairs that *can* overlap: those whose centres were closer than
r_i + r_j + 2√2·``margin`` when the list was built at ``ref``.  While no disk is more than
``margin`` [px] per axis from ``ref``, every other pair is at least r_i + r_j apart, so the
exact overlap test on the candidates finds the same hits, in the same (``np.triu_indices``)
order, as the all-pairs scan.  The cache also holds the wall limits r ≤ p ≤ size − r, so a
substep in which no moving disk is past a wall costs two comparisons.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.intp]

__all__ = ["PairCache"]

_ROUNDING = 1e-6  # pad [px per px of coordinate scale] that absorbs float rounding


class PairCache:
    """Candidate pairs and wall limits for fixed radii [px] and static mask."""

    def __init__(self, radius: FloatArray, static: BoolArray) -> None:
        self.radius = radius.copy()
        self.static = static.copy()
        self.any_static = bool(static.any())
        self._key = (radius.tobytes(), static.tobytes())
        self.r_min = float(np.min(radius)) if len(radius) else 0.0
        self.exotic = not bool(np.all(radius > 0.0))  # r ≤ 0 or NaN: take reference paths
        n = len(radius)
        self.reach = radius[:, None] + radius[None, :]  # r_i + r_j
        finite = self.reach[np.isfinite(self.reach)]
        self.reach_max = float(finite.max()) if finite.size else 0.0  # for the rounding pad
        eligible = np.triu(np.ones((n, n), dtype=bool), k=1)
        self.eligible = eligible & ~(static[:, None] & static[None, :])
        self.bounds: tuple[float, float] | None = None
        self.exotic_walls = True
        self.lo = self.hi = np.zeros((n, 2))
        self.ref: FloatArray | None = None
        self.margin = 0.0
        self.ci: IntArray = np.zeros(0, dtype=np.intp)
        self.cj: IntArray = np.zeros(0, dtype=np.intp)
        self.reach2 = np.zeros(0)

    def matches(self, radius: FloatArray, static: BoolArray) -> bool:
        """Whether the cache was built for these radii and static mask (bit for bit)."""
        return self._key == (radius.tobytes(), static.tobytes())

    # ------------------------------------------------------------------ walls
    def set_bounds(self, bounds: tuple[float, float]) -> None:
        """Wall limits r ≤ p ≤ size − r per axis; ±inf for static disks (never reflected)."""
        self.bounds = bounds
        self.exotic_walls = self.exotic or not all(math.isfinite(b) for b in bounds)
        r = self.radius[:, None]
        self.lo = np.repeat(r, 2, axis=1)
        self.hi = np.array(bounds, dtype=np.float64) - r
        self.lo[self.static] = -np.inf
        self.hi[self.static] = np.inf

    def outside(self, pos: FloatArray) -> bool:
        """Whether any moving disk is beyond a wall (only then do walls have work)."""
        return bool(np.count_nonzero(pos < self.lo) or np.count_nonzero(pos > self.hi))

    def reflect(self, pos: FloatArray, vel: FloatArray, h: float) -> bool:
        """Specular reflection of the disks beyond a wall; True if one jumped.

        Scalar replay of the vector reference (``disks._reflect_walls``) on the flagged
        (disk, axis) entries only: mirror below r / above size − r, then clamp into
        [r, max(r, size − r)].  Unflagged entries are already inside, so the reference
        leaves them unchanged.  A mirror moves a disk no further than its last move of
        ``v·h`` [px] (``h`` [frames]) if it was inside before that move; a disk that was
        outside, or is clamped, jumps, and the caller must re-validate the broad phase.
        Requires r > 0 and finite bounds (not ``exotic_walls``).
        """
        flagged = (pos < self.lo) | (pos > self.hi)
        jumped = False
        for k, a in zip(*np.nonzero(flagged), strict=True):
            p, v = float(pos[k, a]), float(vel[k, a])
            lo, hi = float(self.lo[k, a]), float(self.hi[k, a])
            before = p - v * h
            below, above = p < lo, p > hi
            if below:
                p, v = 2 * lo - p, abs(v)
            if above:
                p, v = 2 * hi - p, -abs(v)
            q = min(max(p, lo), max(lo, hi))
            jumped = jumped or q != p or not lo <= before <= hi
            pos[k, a], vel[k, a] = q, v
        return jumped

    # ------------------------------------------------------------------ pairs
    def displacement(self, pos: FloatArray) -> float:
        """Largest per-axis move [px] of any disk since the list was built (inf if none)."""
        if self.ref is None:
            return math.inf
        return float(np.maximum.reduce(np.abs(pos - self.ref), axis=None))

    def rebuild(self, pos: FloatArray, margin: float) -> None:
        """Candidate pairs valid while every disk stays within ``margin`` [px] per axis."""
        scale = float(np.abs(pos).max()) if pos.size else 0.0
        if not math.isfinite(scale):
            finite = np.abs(pos[np.isfinite(pos)])
            scale = float(finite.max()) if finite.size else 0.0
        pad = 2.0 * math.sqrt(2.0) * margin + _ROUNDING * (1.0 + scale + self.reach_max)
        dx = pos[:, 0, None] - pos[None, :, 0]
        dy = pos[:, 1, None] - pos[None, :, 1]
        limit = self.reach + pad
        near = (dx * dx + dy * dy < limit * limit) & self.eligible
        self.ci, self.cj = np.nonzero(near)
        self.reach2 = self.reach[self.ci, self.cj] ** 2
        self.ref, self.margin = pos.copy(), margin
