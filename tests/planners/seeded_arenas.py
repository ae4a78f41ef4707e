"""Seeded paper-like arenas for baseline tests: 2000×2000 px, safety radius 75 px."""

import numpy as np

from planners.types import Problem


def arena(n: int, seed: int, size: float = 2000.0) -> Problem:
    """``n`` seeded obstacles (centres > 100 px apart, zones may overlap), S and E in corners."""
    rng = np.random.default_rng(seed)
    start, goal = np.array([60.0, 60.0]), np.array([size - 60.0, size - 60.0])
    centres: list[np.ndarray] = []
    while len(centres) < n:
        q = rng.uniform(100.0, size - 100.0, 2)
        far_from_ends = min(np.linalg.norm(q - start), np.linalg.norm(q - goal)) > 120.0
        if far_from_ends and all(np.linalg.norm(q - c) > 100.0 for c in centres):
            centres.append(q)
    return Problem.create(start, goal, np.reshape(centres, (-1, 2)), np.full(n, 75.0), [size] * 2)
