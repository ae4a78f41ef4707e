"""Rectangular obstacles: the twin of :mod:`hardware.sim.disks` for the paper's rectangular
obstacles (Fig. S9B; pure numpy, no I/O).

``Rects(pos, vel, half, angle, static)``: N oriented rectangles, centres ``pos`` (N, 2) [px],
velocities ``vel`` (N, 2) [px/frame], half-sides ``half`` (N, 2) [px] along the rectangle's
own axes, orientation ``angle`` (N,) [rad] of its first axis from +x, and a static mask.  An
obstacle translates and never turns (its orientation is fixed), as the disks of Fig. 6A move at
constant velocity.  Mass ∝ area; static rectangles have infinite mass.

Motion (:func:`step_rects`) is the disks' model: constant velocity, specular reflection at the
image border (a rectangle touches the wall x = 0 when its centre is one *extent*
e_x = |cos θ|·a + |sin θ|·b from it), and elastic collisions between rectangles.  Two
rectangles collide when they overlap (separating-axis test over their four edge normals); the
normal n̂ is the axis of least penetration, and the impulse is the disks' law
J = 2 m_i m_j / (m_i + m_j) · ((v_i − v_j)·n̂) along n̂, which conserves momentum and kinetic
energy exactly (no spin: rectangles do not rotate).  The step is split into substeps so that no
rectangle moves more than ``max_fraction`` × the smallest half-side per substep.

The robot's contact is the true signed distance from its centre to each rectangle
(:func:`signed_distance`, positive outside), not a circle around it.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from hardware.sim.disks import reflect_walls

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

__all__ = [
    "Rects",
    "n_substeps",
    "overlap",
    "push_out_of_rects",
    "random_rects",
    "signed_distance",
    "step_rects",
]


@dataclass
class Rects:
    """State of N oriented rectangles: centres [px], velocities [px/frame], half-sides [px],
    orientation [rad], static mask."""

    pos: FloatArray
    vel: FloatArray
    half: FloatArray
    angle: FloatArray
    static: BoolArray

    def __post_init__(self) -> None:
        self.pos = np.asarray(self.pos, dtype=np.float64).reshape(-1, 2)
        self.vel = np.asarray(self.vel, dtype=np.float64).reshape(-1, 2)
        self.half = np.asarray(self.half, dtype=np.float64).reshape(-1, 2)
        self.angle = np.asarray(self.angle, dtype=np.float64).reshape(-1)
        self.static = np.asarray(self.static, dtype=bool).reshape(-1)
        n = len(self.pos)
        if not (len(self.vel) == len(self.half) == len(self.angle) == len(self.static) == n):
            raise ValueError("pos, vel, half, angle and static must have the same length")
        if n and not bool(np.all(self.half > 0.0)):
            raise ValueError("a rectangle's half-sides must be positive")
        self.vel[self.static] = 0.0

    @property
    def n(self) -> int:
        return len(self.pos)

    @property
    def axes(self) -> FloatArray:
        """(N, 2, 2): row k of ``axes[i]`` is rectangle i's unit axis k (k = 0 along a)."""
        c, s = np.cos(self.angle), np.sin(self.angle)
        return np.stack([np.stack([c, s], axis=1), np.stack([-s, c], axis=1)], axis=1)

    @property
    def extent(self) -> FloatArray:
        """(N, 2) half-width and half-height [px] of each axis-aligned bounding box."""
        c, s = np.abs(np.cos(self.angle)), np.abs(np.sin(self.angle))
        a, b = self.half[:, 0], self.half[:, 1]
        return np.stack([c * a + s * b, s * a + c * b], axis=1)

    @property
    def circumradius(self) -> FloatArray:
        """(N,) half-diagonal √(a² + b²) [px]: the smallest circle about the centre holding it."""
        return np.hypot(self.half[:, 0], self.half[:, 1])

    def corners(self) -> FloatArray:
        """(N, 4, 2) corners [px], counter-clockwise in image axes (x right, y down)."""
        ax = self.axes
        u = ax[:, 0] * self.half[:, :1]
        v = ax[:, 1] * self.half[:, 1:]
        c = self.pos
        return np.stack([c + u + v, c - u + v, c - u - v, c + u - v], axis=1)

    def pick(self, k: int) -> Rects:
        """Rectangle ``k`` alone (a one-element :class:`Rects` of views)."""
        sl = slice(k, k + 1)
        return Rects(self.pos[sl], self.vel[sl], self.half[sl], self.angle[sl], self.static[sl])

    def copy(self) -> Rects:
        return Rects(self.pos.copy(), self.vel.copy(), self.half.copy(), self.angle.copy(),
                     self.static.copy())  # fmt: skip

    @classmethod
    def empty(cls) -> Rects:
        z = np.zeros((0, 2))
        return cls(z, z.copy(), z.copy(), np.zeros(0), np.zeros(0, dtype=bool))


def signed_distance(points: FloatArray, rects: Rects) -> FloatArray:
    """(P, N) signed distance [px] from each point to each rectangle: the Euclidean distance to
    the rectangle outside it, minus the depth to its nearest edge inside (0 on the edge)."""
    q, d = _local(np.asarray(points, np.float64).reshape(-1, 2), rects)
    outside = np.hypot(np.maximum(d[..., 0], 0.0), np.maximum(d[..., 1], 0.0))
    inside = np.minimum(np.maximum(d[..., 0], d[..., 1]), 0.0)
    return np.asarray(outside + inside, np.float64)


def _local(points: FloatArray, rects: Rects) -> tuple[FloatArray, FloatArray]:
    """Points in each rectangle's frame, q (P, N, 2), and |q| − half (P, N, 2)."""
    rel = points[:, None, :] - rects.pos[None, :, :]
    q = np.einsum("pnd,nkd->pnk", rel, rects.axes)
    return q, np.abs(q) - rects.half[None, :, :]


def _outward(point: FloatArray, rects: Rects, i: int) -> tuple[float, FloatArray]:
    """Signed distance of ``point`` to rectangle ``i`` and the unit normal pushing it out."""
    c, s = math.cos(rects.angle[i]), math.sin(rects.angle[i])
    u, v = np.array([c, s]), np.array([-s, c])
    rel = point - rects.pos[i]
    q = np.array([rel @ u, rel @ v])
    d = np.abs(q) - rects.half[i]
    sign = np.where(q >= 0.0, 1.0, -1.0)
    if d.max() > 0.0:  # outside: along the direction from the nearest point
        local = np.maximum(d, 0.0) * sign
        dist = float(np.hypot(*local))
        local = local / dist
    else:  # inside (or on the edge): out through the nearest edge
        k = int(np.argmax(d))
        local = np.zeros(2)
        local[k] = sign[k]
        dist = float(d[k])
    return dist, local[0] * u + local[1] * v


def push_out_of_rects(
    pos: FloatArray, radius: float, rects: Rects, iterations: int = 3
) -> set[int]:
    """Move the disc at ``pos`` (in place) out of every rectangle it overlaps (true signed
    distance < ``radius`` [px]); return the indices touched.  Rectangles are not pushed.  A few
    Gauss–Seidel passes settle a robot squeezed between two (cf. ``push_out_of_disks``)."""
    touched: set[int] = set()
    if rects.n == 0:
        return touched
    for _ in range(iterations):
        depth = radius - signed_distance(pos, rects)[0]
        hit = np.flatnonzero(depth > 1e-9)
        if len(hit) == 0:
            break
        touched.update(int(i) for i in hit)
        k = int(hit[np.argmax(depth[hit])])
        dist, normal = _outward(pos, rects, k)
        pos += normal * (radius - dist)
    return touched


def n_substeps(rects: Rects, dt: float, max_fraction: float = 0.25) -> int:
    """Substeps so that no rectangle moves more than ``max_fraction`` × the smallest half-side."""
    if rects.n == 0:
        return 1
    top = float(np.hypot(rects.vel[:, 0], rects.vel[:, 1]).max()) * abs(dt)
    short = float(rects.half.min())
    return 1 if top == 0.0 else max(1, math.ceil(top / (max_fraction * short)))


def step_rects(
    rects: Rects,
    bounds: tuple[float, float] | None = None,
    dt: float = 1.0,
    max_fraction: float = 0.25,
) -> int:
    """Advance ``rects`` by ``dt`` frames in place; the number of rectangle–rectangle
    collisions (impulses applied).  ``bounds`` (W, H) reflects them at the image border."""
    if rects.n == 0:
        return 0
    rects.vel[rects.static] = 0.0
    steps = n_substeps(rects, dt, max_fraction)
    h = dt / steps
    count = 0
    for _ in range(steps):
        rects.pos += rects.vel * h
        if bounds is not None:
            reflect_walls(rects.pos, rects.vel, ~rects.static, rects.extent, bounds)
        count += _resolve_pairs(rects)
    return count


def _resolve_pairs(rects: Rects) -> int:
    """Bounding-circle broad phase, then the separating-axis test and an elastic impulse for
    each overlapping pair, in ``np.triu_indices`` order."""
    pos, reach = rects.pos, rects.circumradius
    d = pos[:, None, :] - pos[None, :, :]
    near = np.einsum("ijd,ijd->ij", d, d) < (reach[:, None] + reach[None, :]) ** 2
    near &= ~(rects.static[:, None] & rects.static[None, :])
    ci, cj = np.nonzero(np.triu(near, k=1))
    count = 0
    for i, j in zip(ci.tolist(), cj.tolist(), strict=True):
        hit = overlap(rects, i, j)
        if hit is not None:
            count += _collide(rects, i, j, *hit)
    return count


def overlap(rects: Rects, i: int, j: int) -> tuple[float, FloatArray] | None:
    """Separating-axis test of rectangles ``i`` and ``j``: None if they do not overlap, else
    (penetration depth [px], unit normal from i to j) along the axis of least penetration."""
    ax = rects.axes
    delta = rects.pos[j] - rects.pos[i]
    best, normal = math.inf, np.zeros(2)
    for axis in (ax[i, 0], ax[i, 1], ax[j, 0], ax[j, 1]):
        ri = rects.half[i, 0] * abs(ax[i, 0] @ axis) + rects.half[i, 1] * abs(ax[i, 1] @ axis)
        rj = rects.half[j, 0] * abs(ax[j, 0] @ axis) + rects.half[j, 1] * abs(ax[j, 1] @ axis)
        gap = float(delta @ axis)
        depth = float(ri + rj) - abs(gap)
        if depth <= 0.0:
            return None
        if depth < best:
            best, normal = depth, (axis if gap >= 0.0 else -axis)
    return best, normal


def _collide(rects: Rects, i: int, j: int, depth: float, n: FloatArray) -> int:
    """Overlap removal along ``n`` and the elastic impulse; 1 if the pair was approaching."""
    area = 4.0 * rects.half[:, 0] * rects.half[:, 1]
    wi = 0.0 if rects.static[i] else float(1.0 / area[i])  # inverse masses
    wj = 0.0 if rects.static[j] else float(1.0 / area[j])
    w = wi + wj
    rects.pos[i] -= n * depth * wi / w
    rects.pos[j] += n * depth * wj / w
    approach = float((rects.vel[i] - rects.vel[j]) @ n)
    if approach <= 0.0:
        return 0
    impulse = 2.0 * approach / w
    rects.vel[i] -= impulse * wi * n
    rects.vel[j] += impulse * wj * n
    return 1


def random_rects(
    rng: np.random.Generator,
    n_dynamic: int,
    n_static: int,
    long_range: tuple[float, float],
    aspect_range: tuple[float, float],
    speed_range: tuple[float, float],
    bounds: tuple[float, float],
    n_directions: int = 16,
    keep_clear: Iterable[tuple[float, float, float]] = (),
    gap: float = 0.0,
    max_tries: int = 20000,
) -> Rects:
    """Random non-overlapping rectangles inside ``bounds``; dynamic ones first, then static.

    Long side uniform in ``long_range`` [px], aspect (long/short) uniform in ``aspect_range``,
    orientation uniform in [0, π), speed uniform in ``speed_range`` [px/frame] along
    2πk/``n_directions``.  ``gap`` [px] is the least free space between two rectangles (each
    inflated by ½·gap for the test) and between a rectangle and a ``keep_clear`` circle
    ``(x, y, r)``.  ValueError if they cannot be placed within ``max_tries`` attempts."""
    n = n_dynamic + n_static
    long = rng.uniform(*long_range, size=n)
    short = long / rng.uniform(*aspect_range, size=n)
    half = 0.5 * np.stack([long, short], axis=1)
    angle = rng.uniform(0.0, math.pi, size=n)
    clear = np.array([tuple(map(float, c)) for c in keep_clear], np.float64).reshape(-1, 3)
    placed = Rects(np.zeros((n, 2)), np.zeros((n, 2)), half + 0.5 * gap, angle, np.ones(n, bool))
    ext = Rects(np.zeros((n, 2)), np.zeros((n, 2)), half, angle, np.ones(n, bool)).extent
    tries = 0
    for k in range(n):
        while True:
            tries += 1
            if tries > max_tries:
                raise ValueError(f"could not place {n} rectangles in {bounds}")
            lo, hi = ext[k], np.asarray(bounds, np.float64) - ext[k]
            placed.pos[k] = lo + (hi - lo) * rng.random(2)
            if _free(placed, k, clear, gap):
                break
    heading = 2.0 * np.pi * rng.integers(0, n_directions, size=n) / n_directions
    speed = rng.uniform(*speed_range, size=n)
    vel = np.stack([speed * np.cos(heading), speed * np.sin(heading)], axis=1)
    return Rects(placed.pos.copy(), vel, half, angle, np.arange(n) >= n_dynamic)


def _free(placed: Rects, k: int, clear: FloatArray, gap: float) -> bool:
    """Whether rectangle ``k`` of ``placed`` (inflated by ½·gap) is clear of the ones before it
    and of the ``clear`` circles."""
    if len(clear):
        dist = signed_distance(clear[:, :2], placed.pick(k))[:, 0]
        if np.any(dist < clear[:, 2] + 0.5 * gap):
            return False
    return all(overlap(placed, j, k) is None for j in range(k))
