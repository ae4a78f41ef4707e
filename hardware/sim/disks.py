"""Elastic disk dynamics for simulated cells and obstacles (pure numpy, no I/O).

The paper's dynamic scenes (its tables "Simulation environment parameters", Fig. 4A) move each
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
Contacts are detected vectorised (all pairs, O(N²) distances, fine for N ≲ 500) and resolved
pair by pair, so each pair exchanges energy exactly even when a disk touches several others.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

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
    top = float(np.max(np.linalg.norm(disks.vel, axis=1))) * abs(dt)
    r_min = float(np.min(disks.radius))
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
    disks.vel[disks.static] = 0.0
    steps = n_substeps(disks, dt, max_fraction)
    h = dt / steps
    iu, ju = np.triu_indices(disks.n, k=1)
    contacts = 0
    for _ in range(steps):
        disks.pos += disks.vel * h
        if bounds is not None:
            _reflect_walls(disks, bounds)
        contacts += _resolve_pairs(disks, iu, ju)
    return contacts


def _reflect_walls(disks: Disks, bounds: tuple[float, float]) -> None:
    """Specular reflection at the rectangle [0, W] × [0, H] (moving disks only)."""
    moving = ~disks.static
    for axis, size in enumerate(bounds):
        lo = disks.radius
        hi = size - disks.radius
        p = disks.pos[:, axis]
        v = disks.vel[:, axis]
        below = moving & (p < lo)
        above = moving & (p > hi)
        p[below] = 2 * lo[below] - p[below]
        p[above] = 2 * hi[above] - p[above]
        v[below] = np.abs(v[below])
        v[above] = -np.abs(v[above])
        np.clip(p, lo, np.maximum(lo, hi), out=p, where=moving)


def _resolve_pairs(disks: Disks, iu: NDArray[np.intp], ju: NDArray[np.intp]) -> int:
    """Detect overlapping pairs (vectorised) and apply elastic impulses pair by pair."""
    d = disks.pos[ju] - disks.pos[iu]
    dist2 = np.einsum("kd,kd->k", d, d)
    reach = disks.radius[iu] + disks.radius[ju]
    hit = (dist2 < reach**2) & ~(disks.static[iu] & disks.static[ju])
    count = 0
    for i, j in zip(iu[hit].tolist(), ju[hit].tolist(), strict=True):
        count += _collide(disks, i, j)
    return count


def _collide(disks: Disks, i: int, j: int) -> int:
    """Elastic impulse and overlap removal for one pair; 1 if they were approaching."""
    delta = disks.pos[j] - disks.pos[i]
    dist = float(math.hypot(delta[0], delta[1]))
    normal = delta / dist if dist > 1e-12 else np.array([1.0, 0.0])
    si, sj = bool(disks.static[i]), bool(disks.static[j])
    wi = 0.0 if si else 1.0 / disks.radius[i] ** 2  # inverse masses
    wj = 0.0 if sj else 1.0 / disks.radius[j] ** 2
    overlap = disks.radius[i] + disks.radius[j] - dist
    if overlap > 0.0:  # positional correction: no effect on momentum or energy
        disks.pos[i] -= normal * overlap * wi / (wi + wj)
        disks.pos[j] += normal * overlap * wj / (wi + wj)
    approach = float(np.dot(disks.vel[i] - disks.vel[j], normal))
    if approach <= 0.0:
        return 0
    impulse = 2.0 * approach / (wi + wj)  # = 2 m_i m_j/(m_i+m_j) · v_rel·n̂
    disks.vel[i] -= impulse * wi * normal
    disks.vel[j] += impulse * wj * normal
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
    """Rejection-sample centres so disks overlap neither each other nor ``keep_clear``."""
    placed_c: list[FloatArray] = [np.array(c[:2]) for c in keep_clear]
    placed_r: list[float] = [float(c[2]) for c in keep_clear]
    out = np.zeros((len(radii), 2))
    tries = 0
    for idx, r in enumerate(radii):
        while True:
            tries += 1
            if tries > max_tries:
                raise ValueError(f"could not place {len(radii)} disks in {bounds}")
            c = rng.uniform([r, r], [bounds[0] - r, bounds[1] - r])
            if not placed_c or _is_free(c, r + gap, np.array(placed_c), np.array(placed_r)):
                break
        out[idx] = c
        placed_c.append(c)
        placed_r.append(float(r))
    return out


def _is_free(c: FloatArray, r: float, centres: FloatArray, radii: FloatArray) -> bool:
    return bool(np.all(np.linalg.norm(centres - c, axis=1) >= radii + r))
