"""Elastic disk dynamics for simulated cells and obstacles (pure numpy, no I/O).

The paper's dynamic scenes (its tables "Simulation environment parameters", Fig. 6A) move each
obstacle at constant speed in one of 16 evenly spaced directions, with elastic collisions
against the walls and against each other.  This module is that model and nothing else; the RL
training env and :mod:`hardware.sim.world` both build on it.

Stable API
----------
``Disks(pos, vel, radius, static)``
    Mutable dataclass.  ``pos`` (N, 2) centres [px], ``vel`` (N, 2) [px/frame], ``radius``
    (N,) [px], ``static`` (N,) bool.  Static disks have infinite mass and never move (their
    velocity is forced to 0).  Mass of a moving disk is ∝ r² (``Disks.mass``).
``step_disks(disks, bounds=(W, H), dt=1.0, max_fraction=0.25) -> int``
    Advance ``dt`` frames in place.  The step is split into substeps so that no disk moves
    more than ``max_fraction`` × the smallest radius per substep (no tunnelling).  Walls at
    x = 0, x = W, y = 0, y = H reflect disks specularly; ``bounds=None`` means no walls.
    Returns the number of disk–disk collision events (impulses applied) during the call.
``n_substeps(disks, dt, max_fraction=0.25) -> int``
    The substep count ``step_disks`` uses (for callers that co-integrate other bodies).
``random_disks(rng, n_dynamic, n_static, radius_range, speed_range, bounds, n_directions=16,
keep_clear=(), gap=0.0, max_tries=20000) -> Disks``
    Non-overlapping random placement; the first ``n_dynamic`` disks move (speed uniform in
    ``speed_range``, heading ``2πk/n_directions``), the remaining ``n_static`` are static.
    ``keep_clear`` is a list of ``(x, y, r)`` circles no disk may overlap (robot start,
    targets).

Collision law: for an approaching, overlapping pair with unit normal n̂ (i→j) and masses
m_i, m_j, the impulse J = 2 m_i m_j / (m_i + m_j) · ((v_i − v_j)·n̂) conserves momentum and
kinetic energy exactly.  A static partner (m_j = ∞) reduces to a specular reflection of v_i.
Contacts are detected vectorised and resolved pair by pair in ``np.triu_indices`` order, so
each pair exchanges energy exactly even when a disk touches several others.  Only the pairs of
a cached broad phase (:mod:`hardware.sim.disk_broadphase`, rebuilt with one N × N distance
broadcast when some disk has moved more than a few frames' worth) get the exact overlap test;
every other pair provably cannot overlap, so the hits, their order and all results are
bit-identical to testing all N(N − 1)/2 pairs each substep.  Walls are only touched in
substeps where a disk is beyond one.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from hardware.sim.disk_broadphase import PairCache

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

__all__ = ["Disks", "n_substeps", "random_disks", "step_disks"]


@dataclass
class Disks:
    """State of N disks: centres [px], velocities [px/frame], radii [px], static mask."""

    pos: FloatArray
    vel: FloatArray
    radius: FloatArray
    static: BoolArray
    _pairs: PairCache | None = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        self.pos = np.asarray(self.pos, dtype=np.float64).reshape(-1, 2)
        self.vel = np.asarray(self.vel, dtype=np.float64).reshape(-1, 2)
        self.radius = np.asarray(self.radius, dtype=np.float64).reshape(-1)
        self.static = np.asarray(self.static, dtype=bool).reshape(-1)
        n = len(self.pos)
        if not (len(self.vel) == len(self.radius) == len(self.static) == n):
            raise ValueError("pos, vel, radius and static must have the same length")
        self.vel[self.static] = 0.0

    @property
    def n(self) -> int:
        return len(self.pos)

    @property
    def mass(self) -> FloatArray:
        """Mass ∝ r² (unit density, unit thickness); +inf for static disks."""
        return np.where(self.static, np.inf, self.radius**2)

    def copy(self) -> Disks:
        return Disks(self.pos.copy(), self.vel.copy(), self.radius.copy(), self.static.copy())

    @classmethod
    def empty(cls) -> Disks:
        return cls(np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0), np.zeros(0, dtype=bool))


def n_substeps(disks: Disks, dt: float, max_fraction: float = 0.25) -> int:
    """Substeps needed so no disk moves more than ``max_fraction`` · min radius per substep."""
    if disks.n == 0:
        return 1
    return _substeps(_top_speed(disks.vel) * abs(dt), float(np.min(disks.radius)), max_fraction)


def _top_speed(vel: FloatArray) -> float:
    """max_i ‖v_i‖ [px/frame]; equals ``max(norm(vel, axis=1))`` bit for bit (√ is monotone)."""
    return math.sqrt(float(np.maximum.reduce(np.einsum("ij,ij->i", vel, vel))))


def _substeps(top: float, r_min: float, max_fraction: float) -> int:
    if top == 0.0 or r_min <= 0.0:
        return 1
    return max(1, math.ceil(top / (max_fraction * r_min)))


def step_disks(
    disks: Disks,
    bounds: tuple[float, float] | None = None,
    dt: float = 1.0,
    max_fraction: float = 0.25,
) -> int:
    """Advance ``disks`` by ``dt`` frames in place; return the number of disk–disk collisions."""
    if disks.n == 0:
        return 0
    cache = _pair_cache(disks, bounds)
    if cache.any_static:
        disks.vel[disks.static] = 0.0
    v_top = _top_speed(disks.vel)
    top = v_top * abs(dt)  # largest move of any disk during this call [px]
    steps = _substeps(top, cache.r_min, max_fraction)
    h = dt / steps
    margin = max(top, _MARGIN_FRAMES * v_top)
    # Moves stay within ``top`` unless a contact or a wall jump displaces a disk; after one,
    # the broad phase is re-validated before every pair test.
    trusted = cache.displacement(disks.pos) + top <= cache.margin <= 4.0 * margin
    if not trusted:
        cache.rebuild(disks.pos, margin)
        trusted = True
    contacts = 0
    for _ in range(steps):
        disks.pos += disks.vel * h
        if bounds is not None and cache.outside(disks.pos):
            if cache.exotic_walls:
                reflect_walls(disks.pos, disks.vel, ~disks.static, disks.radius, bounds)
                trusted = False
            elif cache.reflect(disks.pos, disks.vel, h):
                trusted = False
        if not trusted and cache.displacement(disks.pos) > cache.margin:
            cache.rebuild(disks.pos, margin)
        hits, touched = _resolve_pairs(disks, cache)
        contacts += hits
        trusted = trusted and not touched
    return contacts


_MARGIN_FRAMES = 4.0  # broad-phase margin [frames of top-speed motion]


def _pair_cache(disks: Disks, bounds: tuple[float, float] | None) -> PairCache:
    cache = disks._pairs
    if cache is None or not cache.matches(disks.radius, disks.static):
        cache = disks._pairs = PairCache(disks.radius, disks.static)
    if bounds is not None:
        key = (float(bounds[0]), float(bounds[1]))
        if cache.bounds != key:
            cache.set_bounds(key)
    return cache


def reflect_walls(
    pos: FloatArray,
    vel: FloatArray,
    moving: NDArray[np.bool_],
    extent: FloatArray,
    bounds: tuple[float, float],
) -> None:
    """Specular reflection at the rectangle [0, W] × [0, H] of the ``moving`` bodies, in place;
    ``extent`` [px] is each body's half-extent, (N,) for both axes (a disk's radius) or (N, 2)
    per axis (a rectangle's bounding box)."""
    for axis, size in enumerate(bounds):
        lo = extent if extent.ndim == 1 else extent[:, axis]
        hi = size - lo
        p = pos[:, axis]
        v = vel[:, axis]
        below = moving & (p < lo)
        above = moving & (p > hi)
        p[below] = 2 * lo[below] - p[below]
        p[above] = 2 * hi[above] - p[above]
        v[below] = np.abs(v[below])
        v[above] = -np.abs(v[above])
        np.clip(p, lo, np.maximum(lo, hi), out=p, where=moving)


def _resolve_pairs(disks: Disks, cache: PairCache) -> tuple[int, bool]:
    """Exact overlap test on the candidate pairs, then elastic impulses pair by pair.

    Returns (collisions, whether any pair overlapped, i.e. positions may have changed).
    """
    ci, cj = cache.ci, cache.cj
    if len(ci) == 0:
        return 0, False
    d = disks.pos.take(cj, axis=0) - disks.pos.take(ci, axis=0)
    hit = (np.einsum("kd,kd->k", d, d) < cache.reach2).nonzero()[0]
    if len(hit) == 0:
        return 0, False
    count = 0
    for i, j in zip(ci.take(hit).tolist(), cj.take(hit).tolist(), strict=True):
        count += _collide(disks, i, j)
    return count, True


def _collide(disks: Disks, i: int, j: int) -> int:
    """Elastic impulse and overlap removal for one pair; 1 if they were approaching.

    Scalar float arithmetic in the same operation order as the vector form
    (n̂ = Δ/‖Δ‖, x_i −= n̂·overlap·w_i/(w_i + w_j), v_i −= J·w_i·n̂), so results are identical.
    """
    pos, vel = disks.pos, disks.vel
    xi, yi = pos[i].tolist()
    xj, yj = pos[j].tolist()
    dx, dy = xj - xi, yj - yi
    dist = math.hypot(dx, dy)
    nx, ny = (dx / dist, dy / dist) if dist > 1e-12 else (1.0, 0.0)
    ri, rj = disks.radius[i], disks.radius[j]
    wi = 0.0 if disks.static[i] else float(1.0 / ri**2)  # inverse masses
    wj = 0.0 if disks.static[j] else float(1.0 / rj**2)
    w = wi + wj
    overlap = float(ri + rj) - dist
    if overlap > 0.0:  # positional correction: no effect on momentum or energy
        pos[i] = (xi - nx * overlap * wi / w, yi - ny * overlap * wi / w)
        pos[j] = (xj + nx * overlap * wj / w, yj + ny * overlap * wj / w)
    vxi, vyi = vel[i].tolist()
    vxj, vyj = vel[j].tolist()
    approach = (vxi - vxj) * nx + (vyi - vyj) * ny
    if approach <= 0.0:
        return 0
    impulse = 2.0 * approach / w  # = 2 m_i m_j/(m_i+m_j) · v_rel·n̂
    ki, kj = impulse * wi, impulse * wj
    vel[i] = (vxi - ki * nx, vyi - ki * ny)
    vel[j] = (vxj + kj * nx, vyj + kj * ny)
    return 1


def random_disks(
    rng: np.random.Generator,
    n_dynamic: int,
    n_static: int,
    radius_range: tuple[float, float],
    speed_range: tuple[float, float],
    bounds: tuple[float, float],
    n_directions: int = 16,
    keep_clear: Iterable[tuple[float, float, float]] = (),
    gap: float = 0.0,
    max_tries: int = 20000,
) -> Disks:
    """Random non-overlapping disks inside ``bounds``; dynamic ones first, then static ones.

    Radii are uniform in ``radius_range`` [px]; speeds uniform in ``speed_range`` [px/frame]
    with heading 2πk/``n_directions`` (k uniform).  ``gap`` [px] is the minimum free space
    between any two disks and between disks and ``keep_clear`` circles ``(x, y, r)``.
    Raises ``ValueError`` if the disks cannot be placed within ``max_tries`` attempts.
    """
    n = n_dynamic + n_static
    radii = rng.uniform(radius_range[0], radius_range[1], size=n)
    clear = [tuple(map(float, c)) for c in keep_clear]
    centres = _place(rng, radii, bounds, clear, gap, max_tries)
    k = rng.integers(0, n_directions, size=n)
    heading = 2.0 * np.pi * k / n_directions
    speed = rng.uniform(speed_range[0], speed_range[1], size=n)
    vel = np.stack([speed * np.cos(heading), speed * np.sin(heading)], axis=1)
    static = np.arange(n) >= n_dynamic
    return Disks(centres, vel, radii, static)


def _place(
    rng: np.random.Generator,
    radii: FloatArray,
    bounds: tuple[float, float],
    keep_clear: Sequence[tuple[float, ...]],
    gap: float,
    max_tries: int,
) -> FloatArray:
    """Rejection-sample centres so disks overlap neither each other nor ``keep_clear``.

    Each try draws x then y as ``low + (high − low)·u`` (u = ``rng.random()``), exactly what
    ``rng.uniform(low, high)`` returns; the test against all placed circles is one vector
    operation on preallocated arrays.
    """
    k, n = len(keep_clear), len(radii)
    centres = np.empty((k + n, 2))
    reach = np.empty(k + n)
    for idx, clear in enumerate(keep_clear):
        centres[idx], reach[idx] = clear[:2], clear[2]
    out = np.zeros((n, 2))
    tries = 0
    for idx, r in enumerate(radii):
        m, low = k + idx, float(r)
        span_x, span_y = float(bounds[0] - r) - low, float(bounds[1] - r) - low
        need, placed = reach[:m] + (r + gap), centres[:m]
        while True:
            tries += 1
            if tries > max_tries:
                raise ValueError(f"could not place {n} disks in {bounds}")
            c = (low + span_x * rng.random(), low + span_y * rng.random())
            d = placed - c
            if m == 0 or (np.sqrt(np.einsum("ij,ij->i", d, d)) >= need).all():
                break
        out[idx] = centres[m] = c
        reach[m] = r
    return out
