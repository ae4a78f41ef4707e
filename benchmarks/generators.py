"""Seeded scene generators: the paper's six benchmark arenas and random property scenes.

Arenas (paper, "Performance Evaluation of Global Planner", Fig. 3B): 2000×2000 px, 10–60
circular obstacles of radius 50 px, robot radius 25 px (safety radius 75 px), start near
the upper-left and goal near the lower-right corner, both outside every safety zone.
An arena is crowded like the paper's: at least ``max(2, count // 8)`` safety zones cross the
straight line S→E (whole arenas are redrawn from the seed's stream until one qualifies), so
no arena is solved by the straight line.
Stored as scene JSON in ``benchmarks/arenas/arena_NN.json`` (``python -m benchmarks.generators``
regenerates them bit-identically).

Property scenes (issue 2 §5): 0–80 circles of mixed radii, overlaps allowed, start and goal
in every direction — exactly vertical, exactly horizontal and right-to-left included.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from backend.scene_io import SceneModel, dump_scene, load_scene
from planners.geometry import segment_distances
from planners.types import Problem

ARENA_COUNTS = (10, 20, 30, 40, 50, 60)
ARENA_SIZE = 2000.0
ARENA_START = (60.0, 60.0)
ARENA_GOAL = (1940.0, 1940.0)
OBSTACLE_RADIUS = 50.0
ROBOT_RADIUS = 25.0
ARENA_DIR = Path(__file__).resolve().parent / "arenas"


def make_arena(count: int, seed: int | None = None) -> SceneModel:
    """One arena with ``count`` non-overlapping obstacles (safety zones may overlap)."""
    rng = np.random.default_rng(1000 + count if seed is None else seed)
    ends = np.array([ARENA_START, ARENA_GOAL])
    safety = OBSTACLE_RADIUS + ROBOT_RADIUS
    while True:
        centers = _draw_centers(rng, count, ends, safety)
        blocking = segment_distances(ends[:1], ends[1:], centers)[0] < safety
        if int(blocking.sum()) >= max(2, count // 8):
            break
    obstacles = [{"x": float(x), "y": float(y), "r": OBSTACLE_RADIUS} for x, y in centers]
    return SceneModel.model_validate(
        {
            "width": ARENA_SIZE,
            "height": ARENA_SIZE,
            "robot_radius": ROBOT_RADIUS,
            "start": list(ARENA_START),
            "goal": list(ARENA_GOAL),
            "obstacles": obstacles,
        }
    )


def _draw_centers(
    rng: np.random.Generator, count: int, ends: np.ndarray, safety: float
) -> np.ndarray:
    """``count`` obstacle centres clear of the endpoints and not overlapping each other [px]."""
    centers: list[np.ndarray] = []
    while len(centers) < count:
        c = np.round(rng.uniform(safety, ARENA_SIZE - safety, size=2), 1)
        if np.linalg.norm(ends - c, axis=1).min() <= safety + 5.0:
            continue
        if centers and np.linalg.norm(np.array(centers) - c, axis=1).min() < 2 * OBSTACLE_RADIUS:
            continue
        centers.append(c)
    return np.array(centers)


def arena_path(count: int) -> Path:
    return ARENA_DIR / f"arena_{count}.json"


def load_arenas() -> dict[int, SceneModel]:
    """The six stored arenas keyed by obstacle count."""
    return {n: load_scene(arena_path(n)) for n in ARENA_COUNTS}


def write_arenas(directory: Path = ARENA_DIR) -> list[Path]:
    """Regenerate the stored arena JSON files."""
    directory.mkdir(parents=True, exist_ok=True)
    paths = []
    for n in ARENA_COUNTS:
        path = directory / f"arena_{n}.json"
        dump_scene(make_arena(n), path)
        paths.append(path)
    return paths


def _endpoints(rng: np.random.Generator, size: float) -> tuple[np.ndarray, np.ndarray]:
    """Start/goal pair: random, exactly vertical, exactly horizontal or right-to-left."""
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


if __name__ == "__main__":  # pragma: no cover
    for written in write_arenas():
        print(written)
