"""Seeded 2D scenes with range, for the scaling benchmark (issue 15 §1): n = 10 … 1000.

Every scene is a 2000×2000 px workspace holding ``n`` safety zones (safety radii [px],
robot radius included) in one of five families:

* ``uniform``: centres uniform over the workspace;
* ``clustered``: centres Gaussian around 2–8 cluster seeds (σ = 80–300 px);
* ``chains``: random walks of 4–20 circles whose steps (0.8–1.6 r) are shorter than a
  diameter, so every chain is one overlapping barrier;
* ``corridor``: a straight channel 250–600 px wide at a random angle, walled by two rows of
  overlapping circles, with the rest of the zones inside it and S, E near its two ends;
* ``cells``: walls made of grid cells (paper Fig. 2D, ``backend.vision.cells``): axis-aligned
  bars and L-shapes rasterised on one g×g grid (g = 12–32 px), their boundary cells kept,
  each a zone of radius ½·√2·g + R with R = 25 px.

Radii of the free families follow a drawn coverage: Σ π r² ≈ (0.12–0.32) · area, so a
60-zone scene has r ≈ 75 px as in the paper's arenas, and a 1000-zone one r ≈ 20 px.
Start and goal lie in every direction (general, exactly vertical, exactly horizontal,
right-to-left), at least 800 px apart, both inside the workspace; zones containing an
endpoint are dropped (so a scene may hold a few fewer than ``n``).  The endpoints are redrawn
(up to 30 times) until a zone blocks the straight line S→E, so no scene is trivially straight.
A path need not exist (walls may close); planners must then report a failure, not a path.

The same (family, n, seed) always gives the same scene.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from planners.geometry import segment_distances
from planners.types import FloatArray, Problem

SIZE = 2000.0
ROBOT_RADIUS = 25.0
FAMILIES = ("uniform", "clustered", "chains", "corridor", "cells")
MIN_SPAN = 800.0  # [px] shortest S→E distance
_ENDPOINT_TRIES = 30


@dataclass(frozen=True, slots=True)
class Scene:
    """One generated scene: its recipe (family, nominal n, seed) and the problem."""

    family: str
    n: int
    seed: int
    problem: Problem


def generate(family: str, n: int, seed: int) -> Scene:
    """The scene of ``family`` with ``n`` zones (nominal) drawn from ``seed``."""
    if family not in FAMILIES:
        raise ValueError(f"unknown family {family!r}; choose from {', '.join(FAMILIES)}")
    if n < 1:
        raise ValueError("n must be ≥ 1")
    rng = np.random.default_rng([seed, n, FAMILIES.index(family)])
    if family == "corridor":
        centers, radii, ends = _corridor(rng, n)
    else:
        centers, radii = _ZONES[family](rng, n)
        ends = None
    problem = _with_endpoints(rng, centers, radii, ends)
    return Scene(family, n, seed, problem)


def scene_set(n: int, count: int, seed: int = 0) -> list[Scene]:
    """``count`` scenes with ``n`` zones, families in turn, seeds ``seed``, ``seed`` + 1, …"""
    return [generate(FAMILIES[k % len(FAMILIES)], n, seed + k) for k in range(count)]


def _coverage_radii(rng: np.random.Generator, n: int, area: float) -> FloatArray:
    """Radii (n,) [px] with Σ π r² ≈ coverage · area, each jittered ×0.6–1.4."""
    coverage = rng.uniform(0.12, 0.32)
    base = math.sqrt(coverage * area / (math.pi * n))
    return base * rng.uniform(0.6, 1.4, n)


def _uniform(rng: np.random.Generator, n: int) -> tuple[FloatArray, FloatArray]:
    return rng.uniform(0.0, SIZE, (n, 2)), _coverage_radii(rng, n, SIZE * SIZE)


def _clustered(rng: np.random.Generator, n: int) -> tuple[FloatArray, FloatArray]:
    k = int(rng.integers(2, 9))
    seeds = rng.uniform(0.15 * SIZE, 0.85 * SIZE, (k, 2))
    sigma = rng.uniform(80.0, 300.0, k)
    which = rng.integers(k, size=n)
    centers = seeds[which] + sigma[which, None] * rng.standard_normal((n, 2))
    return np.clip(centers, 0.0, SIZE), _coverage_radii(rng, n, SIZE * SIZE)


def _chains(rng: np.random.Generator, n: int) -> tuple[FloatArray, FloatArray]:
    radii = _coverage_radii(rng, n, SIZE * SIZE)
    centers = np.empty((n, 2))
    k = 0
    while k < n:
        length = min(int(rng.integers(4, 21)), n - k)
        p = rng.uniform(0.0, SIZE, 2)
        heading = rng.uniform(0.0, 2.0 * math.pi)
        for j in range(k, k + length):
            centers[j] = p
            heading += rng.normal(0.0, 0.35)
            step = rng.uniform(0.8, 1.6) * radii[j]
            p = np.clip(p + step * np.array([math.cos(heading), math.sin(heading)]), 0.0, SIZE)
        k += length
    return centers, radii


def _corridor(rng: np.random.Generator, n: int) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Two walls of overlapping circles along a channel; S, E near its two ends."""
    angle = rng.uniform(0.0, 2.0 * math.pi)
    axis = np.array([math.cos(angle), math.sin(angle)])
    normal = np.array([-axis[1], axis[0]])
    middle = np.full(2, SIZE / 2) + rng.uniform(-200.0, 200.0, 2)
    half_width = 0.5 * rng.uniform(250.0, 600.0)
    length = 1.6 * SIZE
    per_wall = max(1, n // 4)
    spacing = length / per_wall
    wall_r = float(np.clip(0.65 * spacing, 20.0, 150.0))
    along = (np.arange(per_wall) + rng.uniform(0.0, 1.0)) * spacing - length / 2
    walls = [
        middle + np.outer(along, axis) + sign * (half_width + wall_r) * normal
        for sign in (-1.0, 1.0)
    ]
    inside = n - 2 * per_wall
    u = rng.uniform(-length / 2, length / 2, inside)
    v = rng.uniform(-half_width, half_width, inside)
    interior = middle + np.outer(u, axis) + np.outer(v, normal)
    area = 2.0 * half_width * min(length, SIZE)
    inner_r = _coverage_radii(rng, max(inside, 1), area)[:inside] * 0.6
    centers = np.vstack([*walls, interior])
    radii = np.concatenate([np.full(2 * per_wall, wall_r), inner_r])
    lateral = rng.uniform(-0.6, 0.6, 2) * half_width
    sign = 1.0 if rng.uniform() < 0.5 else -1.0
    ends = np.stack(
        [
            _inside_along(middle + lateral[0] * normal, -sign * axis, rng),
            _inside_along(middle + lateral[1] * normal, sign * axis, rng),
        ]
    )
    return centers, radii, ends


def _inside_along(p: FloatArray, w: FloatArray, rng: np.random.Generator) -> FloatArray:
    """A point 75–95 % of the way from p along w to 30 px before the workspace border."""
    margin = 30.0
    limits = [
        ((SIZE - margin - p[k]) if w[k] > 0 else (margin - p[k])) / w[k]
        for k in (0, 1)
        if abs(w[k]) > 1e-12
    ]
    return p + rng.uniform(0.75, 0.95) * max(0.0, min(limits)) * w


def _cells(rng: np.random.Generator, n: int) -> tuple[FloatArray, FloatArray]:
    """Boundary cells of random bars and L-shapes on one g-grid, until there are ≥ n."""
    g = float(rng.uniform(12.0, 32.0))
    cols = int(SIZE // g)
    taken = np.zeros((cols, cols), dtype=bool)
    cells: list[tuple[int, int]] = []
    while len(cells) < n:
        shape = np.zeros_like(taken)
        for _ in range(1 + int(rng.integers(2))):  # a bar, or two bars sharing a corner
            long_ = int(rng.integers(max(3, cols // 10), max(4, cols // 2)))
            thick = int(rng.integers(1, 4))
            x0, y0 = (int(v) for v in rng.integers(0, cols, 2))
            w, h = (long_, thick) if rng.uniform() < 0.5 else (thick, long_)
            shape[x0 : x0 + w, y0 : y0 + h] = True
        edge = shape & ~_interior(shape)
        for i, j in zip(*np.nonzero(edge & ~taken), strict=True):
            cells.append((int(i), int(j)))
        taken |= edge
    order = rng.permutation(len(cells))[:n] if len(cells) > n else np.arange(len(cells))
    ij = np.array(cells, dtype=np.float64)[np.sort(order)]
    centers = (ij + 0.5) * g
    return centers, np.full(len(centers), 0.5 * math.sqrt(2.0) * g + ROBOT_RADIUS)


def _interior(mask: np.ndarray) -> np.ndarray:
    """Cells whose four neighbours are all in ``mask`` (a cell off the grid counts as out)."""
    inner = mask.copy()
    inner[1:, :] &= mask[:-1, :]
    inner[:-1, :] &= mask[1:, :]
    inner[:, 1:] &= mask[:, :-1]
    inner[:, :-1] &= mask[:, 1:]
    inner[0, :] = inner[-1, :] = inner[:, 0] = inner[:, -1] = False
    return inner


_ZONES = {"uniform": _uniform, "clustered": _clustered, "chains": _chains, "cells": _cells}


def _draw_endpoints(rng: np.random.Generator) -> FloatArray:
    """S, E: general, exactly vertical, exactly horizontal or right-to-left, ≥ MIN_SPAN apart."""
    lo, hi = 0.03 * SIZE, 0.97 * SIZE
    while True:
        s, e = rng.uniform(lo, hi, 2), rng.uniform(lo, hi, 2)
        kind = int(rng.integers(4))
        if kind == 1:
            e[0] = s[0]
        elif kind == 2:
            e[1] = s[1]
        elif kind == 3 and e[0] > s[0]:
            s[0], e[0] = e[0], s[0]
        if np.linalg.norm(e - s) >= MIN_SPAN:
            return np.stack([s, e])


def _with_endpoints(
    rng: np.random.Generator, centers: FloatArray, radii: FloatArray, ends: FloatArray | None
) -> Problem:
    """The problem with free endpoints whose straight line is blocked (when it can be)."""
    for attempt in range(_ENDPOINT_TRIES):
        pair = ends if ends is not None and attempt == 0 else _draw_endpoints(rng)
        gap = np.linalg.norm(centers[:, None, :] - pair[None, :, :], axis=2) - radii[:, None]
        keep = gap.min(axis=1) > 1.0
        c, r = centers[keep], radii[keep]
        if len(r) and (segment_distances(pair[:1], pair[1:], c)[0] < r).any():
            break
    return Problem.create(pair[0], pair[1], c, r, bounds=(SIZE, SIZE))
