"""Seeded scenes for the planner tests, independent of the ``benchmarks`` package.

* :func:`paper_arenas` reads the six Fig. 3 arenas (``benchmarks/arenas/arena_NN.json``)
  as data: safety radius = obstacle radius + robot radius + inflation [px].
* :func:`random_problems`: the 2D property distribution (0–80 circles of radius 10–160 px,
  overlaps allowed, start/goal general, vertical, horizontal or right-to-left).
* :func:`sphere_scene`: 3D spheres (radius 40–90 px) in a 1000³ px box, uniform or in a
  200 px cylinder around S→E ("corridor").

The draws replicate the generators the tests were written against seed for seed, so the
seeded expectations in the tests keep their meaning.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from planners.types import FloatArray, Problem

ARENA_COUNTS = (10, 20, 30, 40, 50, 60)
ARENA_DIR = Path(__file__).resolve().parents[2] / "benchmarks" / "arenas"
SPHERE_BOX = 1000.0
SPHERE_MARGIN = 50.0


def paper_arena(count: int) -> Problem:
    """The stored Fig. 3 arena with ``count`` obstacles as a 2D problem."""
    scene = json.loads((ARENA_DIR / f"arena_{count}.json").read_text())
    obstacles = scene["obstacles"]
    centers = [(o["x"], o["y"]) for o in obstacles]
    radii = [o["r"] + scene["robot_radius"] + o.get("inflate", 0.0) for o in obstacles]
    bounds = (scene["width"], scene["height"])
    return Problem.create(scene["start"], scene["goal"], centers, radii, bounds)


def paper_arenas() -> dict[int, Problem]:
    """The six Fig. 3 arenas keyed by obstacle count."""
    return {n: paper_arena(n) for n in ARENA_COUNTS}


def _endpoints(rng: np.random.Generator, size: float) -> tuple[np.ndarray, np.ndarray]:
    s = rng.uniform(0.05 * size, 0.95 * size, 2)
    g = rng.uniform(0.05 * size, 0.95 * size, 2)
    kind = int(rng.integers(4))
    if kind == 1:
        g[0] = s[0]
    elif kind == 2:
        g[1] = s[1]
    elif kind == 3 and g[0] > s[0]:
        s[0], g[0] = g[0], s[0]
    return s, g


def random_problem(rng: np.random.Generator, size: float = 2000.0) -> Problem:
    """One property-distribution scene; circles containing an endpoint are dropped."""
    s, g = _endpoints(rng, size)
    n = int(rng.integers(0, 81))
    centers = rng.uniform(0.0, size, (n, 2))
    radii = rng.uniform(10.0, 160.0, n)
    ends = np.stack([s, g])
    dist = np.linalg.norm(centers[:, None, :] - ends[None, :, :], axis=2).min(axis=1)
    keep = dist > radii + 1.0
    return Problem.create(s, g, centers[keep], radii[keep], bounds=(size, size))


def random_problems(count: int, seed: int = 0) -> list[Problem]:
    """``count`` property-distribution scenes from one seed."""
    rng = np.random.default_rng(seed)
    return [random_problem(rng) for _ in range(count)]


def sphere_scene(spheres: int, seed: int, layout: str = "uniform") -> Problem:
    """``spheres`` seeded spheres clear of S = (50, 50, 50) and E = (950, 950, 950)."""
    rng = np.random.default_rng(seed)
    start, goal = np.full(3, SPHERE_MARGIN), np.full(3, SPHERE_BOX - SPHERE_MARGIN)
    centres, radii = np.zeros((0, 3)), np.zeros(0)
    while len(radii) < spheres:
        if layout == "corridor":
            c = _cylinder(rng, spheres, start, goal)
        else:
            c = rng.uniform(100.0, SPHERE_BOX - 100.0, (spheres, 3))
        r = rng.uniform(40.0, 90.0, spheres)
        far = np.minimum(np.linalg.norm(c - start, axis=1), np.linalg.norm(c - goal, axis=1))
        ok = far > r + 10.0
        centres, radii = np.vstack([centres, c[ok]]), np.concatenate([radii, r[ok]])
    box = [SPHERE_BOX] * 3
    return Problem.create(start, goal, centres[:spheres], radii[:spheres], box)


def _cylinder(rng: np.random.Generator, k: int, start: FloatArray, goal: FloatArray) -> FloatArray:
    """Centres uniform in a cylinder of radius 200 px around S→E [px]."""
    d = (goal - start) / np.linalg.norm(goal - start)
    a = np.cross(d, [1.0, 0.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(d, a)
    t = rng.uniform(0.05, 0.95, k)
    rho, ang = 200.0 * np.sqrt(rng.uniform(0.0, 1.0, k)), rng.uniform(0.0, 2 * np.pi, k)
    off: FloatArray = rho[:, None] * (np.cos(ang)[:, None] * a + np.sin(ang)[:, None] * b)
    return start + t[:, None] * (goal - start) + off
