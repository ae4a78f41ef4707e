"""Weighted A* on an 8-connected grid (paper, Supplementary Text, "Weighted A* Implementation").

``f(n) = g(n) + w·h(n)`` with move costs 1 (horizontal/vertical) and √2 (diagonal) in cell
units, the Euclidean heuristic and ``w = 1.5``; ``w = 1`` is plain A*, optimal on its grid.
The open list is a binary heap (``heapq``) with lazy deletion.

Grid: square cells of ``cell`` [px] (default 10 px) covering ``problem.bounds`` (or the
bounding box of S, E and the zones), with the start, goal and zones always inside.
Traversability deviates from the paper's test ``‖x − c_i‖ > r_i`` in one documented way:
a cell centre must lie outside the *chord-safe* radius ``sqrt(r_i² + cell²/2)`` (0.33 px
more than r_i for r = 75 px, cell = 10 px).  A straight move of length ≤ cell·√2 between two
such centres provably clears the true zone, so the cell-centre polyline is valid by
construction instead of clipping circles between centres.  S and E are joined to the
nearest traversable cell centre they see; the final polyline S → centres → E is validated
with the exact segment test and reported FAILED if it were ever invalid.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from planners.geometry import (
    endpoint_status,
    insert_waypoints,
    path_is_valid,
    polyline_length,
    segments_blocked,
)
from planners.registry import PlannerOptions
from planners.sequential import plan_2d
from planners.types import FloatArray, Plan, PlanStatus, Problem, failed_plan, stopwatch

NAME = "wastar"
BoolGrid = NDArray[np.bool_]
SQRT2 = math.sqrt(2.0)
_MOVES = [(1, 0, 1.0), (-1, 0, 1.0), (0, 1, 1.0), (0, -1, 1.0)] + [
    (di, dj, SQRT2) for di in (1, -1) for dj in (1, -1)
]


@dataclass(frozen=True, slots=True)
class Grid:
    """Cell (i, j) has centre ``origin + (i + ½, j + ½)·cell`` [px]; ``free`` is (nx, ny)."""

    origin: FloatArray
    cell: float
    free: BoolGrid

    def centre(self, ij: NDArray[np.int64]) -> FloatArray:
        return self.origin + (np.asarray(ij, dtype=np.float64) + 0.5) * self.cell


def build_grid(problem: Problem, cell: float) -> Grid:
    """Vectorised occupancy: a cell is free iff its centre clears every chord-safe radius."""
    pts = np.vstack([problem.start, problem.goal, problem.via, problem.centers])
    rmax = float(problem.radii.max(initial=0.0))
    if problem.bounds is not None:  # the workspace [0, W] × [0, H], grown to hold S and E
        lo = np.minimum(pts.min(axis=0), 0.0)
        hi = np.maximum(pts.max(axis=0), problem.bounds[:2])
    else:
        lo, hi = pts.min(axis=0) - rmax - cell, pts.max(axis=0) + rmax + cell
    shape = np.maximum(np.ceil((hi - lo) / cell).astype(np.int64), 1)
    xs = lo[0] + (np.arange(shape[0]) + 0.5) * cell
    ys = lo[1] + (np.arange(shape[1]) + 0.5) * cell
    free = np.ones((int(shape[0]), int(shape[1])), dtype=bool)
    safe2 = problem.radii**2 + 0.5 * cell**2
    for c, s2 in zip(problem.centers, safe2, strict=True):  # touch only each zone's box
        reach = math.sqrt(s2)
        i0, i1 = np.searchsorted(xs, [c[0] - reach, c[0] + reach])
        j0, j1 = np.searchsorted(ys, [c[1] - reach, c[1] + reach])
        dx2 = (xs[i0:i1, None] - c[0]) ** 2
        dy2 = (ys[None, j0:j1] - c[1]) ** 2
        free[i0:i1, j0:j1] &= dx2 + dy2 > s2
    return Grid(lo, cell, free)


def weighted_astar(
    free: BoolGrid, start: tuple[int, int], goal: tuple[int, int], weight: float = 1.5
) -> tuple[list[tuple[int, int]], float]:
    """WA* over free cells; returns (cells start→goal, cost in cell units) or ([], inf)."""
    nx, ny = free.shape
    if not (free[start] and free[goal]):
        return [], math.inf
    gi, gj = goal
    g = np.full(free.shape, np.inf)
    parent = np.full(free.shape, -1, dtype=np.int64)
    closed = np.zeros(free.shape, dtype=bool)
    g[start] = 0.0
    heap: list[tuple[float, float, int, int]] = [(weight * math.dist(start, goal), 0.0, *start)]
    while heap:
        _, gc, i, j = heapq.heappop(heap)
        if closed[i, j]:
            continue
        closed[i, j] = True
        if (i, j) == goal:
            return _backtrack(parent, goal, ny), gc
        for di, dj, step in _MOVES:
            a, b = i + di, j + dj
            if 0 <= a < nx and 0 <= b < ny and free[a, b] and not closed[a, b]:
                cost = gc + step
                if cost < g[a, b]:
                    g[a, b] = cost
                    parent[a, b] = i * ny + j
                    f = cost + weight * math.hypot(gi - a, gj - b)
                    heapq.heappush(heap, (f, cost, a, b))
    return [], math.inf


def _backtrack(parent: NDArray[np.int64], goal: tuple[int, int], ny: int) -> list[tuple[int, int]]:
    cells = [goal]
    while parent[cells[-1]] >= 0:
        k = int(parent[cells[-1]])
        cells.append((k // ny, k % ny))
    return cells[::-1]


def _attach(point: FloatArray, grid: Grid, problem: Problem) -> tuple[int, int] | None:
    """Nearest free cell within two cells of ``point`` whose centre it sees directly."""
    base = np.floor((point - grid.origin) / grid.cell).astype(np.int64)
    offs = np.stack(np.meshgrid(np.arange(-2, 3), np.arange(-2, 3), indexing="ij"), -1)
    cand = (base + offs.reshape(-1, 2)).astype(np.int64)
    inside = np.all((cand >= 0) & (cand < np.array(grid.free.shape)), axis=1)
    cand = cand[inside]
    cand = cand[grid.free[cand[:, 0], cand[:, 1]]]
    if len(cand) == 0:
        return None
    centres = grid.centre(cand)
    seen = ~segments_blocked(
        np.repeat(point[None, :], len(cand), 0), centres, problem.centers, problem.radii
    ).astype(bool)
    if not seen.any():
        return None
    dist = np.linalg.norm(centres - point, axis=1)
    k = int(np.flatnonzero(seen)[np.argmin(dist[seen])])
    return int(cand[k, 0]), int(cand[k, 1])


def _turns(points: FloatArray) -> FloatArray:
    """Keep S, E and the vertices where the polyline changes direction."""
    if len(points) <= 2:
        return points
    d = np.diff(points, axis=0)
    cross = d[:-1, 0] * d[1:, 1] - d[:-1, 1] * d[1:, 0]
    dot = np.einsum("kd,kd->k", d[:-1], d[1:])
    bend = (np.abs(cross) > 1e-9) | (dot < 0)
    return np.vstack([points[:1], points[1:-1][bend], points[-1:]])


@dataclass(slots=True)
class WAStarPlanner:
    """:class:`planners.types.Planner` for weighted A*; ``cell`` [px], ``spacing`` h [px]."""

    cell: float = 10.0
    weight: float = 1.5
    spacing: float = 10.0
    name: str = NAME

    def plan(self, problem: Problem) -> Plan:
        return plan_2d(problem, NAME, "WA*", self._plan_leg)

    def _plan_leg(self, problem: Problem) -> Plan:
        with stopwatch() as elapsed:
            status = endpoint_status(problem)
            if status is not None:
                return failed_plan(NAME, problem, status, elapsed())
            grid = build_grid(problem, self.cell)
            start, goal = (
                _attach(problem.start, grid, problem),
                _attach(problem.goal, grid, problem),
            )
            if start is None or goal is None:
                return failed_plan(NAME, problem, PlanStatus.FAILED, elapsed())
            cells, cost = weighted_astar(grid.free, start, goal, self.weight)
            if not cells:
                return failed_plan(NAME, problem, PlanStatus.FAILED, elapsed())
            centres = grid.centre(np.array(cells, dtype=np.int64))
            poly = np.vstack([problem.start, centres, problem.goal])
            if not path_is_valid(poly, problem):
                return failed_plan(NAME, problem, PlanStatus.FAILED, elapsed())
            waypoints = insert_waypoints(poly, self.spacing)
            info: dict[str, float | int | str] = {"grid_cost": cost, "cells": len(cells)}
            return Plan(
                NAME,
                PlanStatus.EXACT,
                _turns(poly),
                waypoints,
                polyline_length(waypoints),
                elapsed(),
                info,
            )


def make(options: PlannerOptions) -> WAStarPlanner:
    """Registry factory: default 10 px cells, w = 1.5, waypoint spacing ``options.spacing``."""
    return WAStarPlanner(spacing=options.spacing)
