"""Rapidly exploring random tree (paper, Supplementary Text, "Rapidly Exploring Random Tree
Implementation"; LaValle 1998).

Samples x_rand uniformly in Ω = [0, W] × [0, H] (``problem.bounds``; without bounds, the box
around S, E and the zones), extends the nearest tree node by at most Δs = 50 px towards it
(paper Eq. for x_new; a sample closer than Δs is taken as is), and accepts the edge when it
clears every zone (exact segment test).  Once ‖x_new − E‖ ≤ δ_tol = 50 px the final segment
x_new → E is validated the same way and the goal is attached.  No goal bias, no rewiring
and no smoothing, as in the paper.  Seeded (``numpy.random.default_rng``); gives up with
FAILED after ``max_iterations`` samples.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planners.geometry import (
    endpoint_status,
    insert_waypoints,
    polyline_length,
    segments_blocked,
)
from planners.registry import PlannerOptions
from planners.sequential import plan_2d
from planners.types import FloatArray, Plan, PlanStatus, Problem, failed_plan, stopwatch

NAME = "rrt"


@dataclass(frozen=True, slots=True)
class RRTConfig:
    """Step Δs [px], goal tolerance δ_tol [px] and the sample budget."""

    step: float = 50.0
    goal_tolerance: float = 50.0
    max_iterations: int = 50_000


def sampling_box(problem: Problem) -> tuple[FloatArray, FloatArray]:
    """Ω as (low, high) corners [px]."""
    if problem.bounds is not None:
        return np.zeros(2), problem.bounds[:2].astype(np.float64)
    pts = np.vstack([problem.start, problem.goal, problem.centers])
    pad = float(problem.radii.max(initial=0.0))
    return pts.min(axis=0) - pad, pts.max(axis=0) + pad


class _Tree:
    """Growing node array with parent indices (amortised doubling)."""

    def __init__(self, root: FloatArray) -> None:
        self.points = np.zeros((1024, 2))
        self.parent = np.full(1024, -1, dtype=np.int64)
        self.points[0] = root
        self.size = 1

    def nearest(self, x: FloatArray) -> int:
        d = self.points[: self.size] - x
        return int(np.argmin(np.einsum("kd,kd->k", d, d)))

    def add(self, x: FloatArray, parent: int) -> int:
        if self.size == len(self.points):
            self.points = np.vstack([self.points, np.zeros_like(self.points)])
            self.parent = np.concatenate([self.parent, np.full(len(self.parent), -1)])
        self.points[self.size], self.parent[self.size] = x, parent
        self.size += 1
        return self.size - 1

    def branch(self, leaf: int) -> FloatArray:
        """Points from the root to ``leaf``."""
        idx = [leaf]
        while self.parent[idx[-1]] >= 0:
            idx.append(int(self.parent[idx[-1]]))
        return self.points[idx[::-1]].copy()


def grow(problem: Problem, cfg: RRTConfig, seed: int) -> tuple[FloatArray | None, int, int]:
    """Run RRT; returns (path S…E or None, iterations used, tree size)."""
    rng = np.random.default_rng(seed)
    lo, hi = sampling_box(problem)
    tree = _Tree(problem.start)
    goal, c, r = problem.goal, problem.centers, problem.radii

    def free(a: FloatArray, b: FloatArray) -> bool:
        return not bool(segments_blocked(a[None, :], b[None, :], c, r)[0])

    if np.linalg.norm(goal - problem.start) <= cfg.goal_tolerance and free(problem.start, goal):
        return np.stack([problem.start, goal]), 0, 1
    for it in range(1, cfg.max_iterations + 1):
        x_rand = rng.uniform(lo, hi)
        near = tree.nearest(x_rand)
        x_near = tree.points[near]
        gap = float(np.linalg.norm(x_rand - x_near))
        if gap == 0.0:
            continue
        x_new = x_rand if gap <= cfg.step else x_near + cfg.step * (x_rand - x_near) / gap
        if not free(x_near, x_new):
            continue
        k = tree.add(x_new, near)
        if np.linalg.norm(x_new - goal) <= cfg.goal_tolerance and free(x_new, goal):
            return np.vstack([tree.branch(k), goal[None, :]]), it, tree.size
    return None, cfg.max_iterations, tree.size


@dataclass(slots=True)
class RRTPlanner:
    """:class:`planners.types.Planner` for the RRT baseline (seeded)."""

    seed: int = 0
    spacing: float = 10.0
    config: RRTConfig = RRTConfig()
    name: str = NAME

    def plan(self, problem: Problem) -> Plan:
        return plan_2d(problem, NAME, "RRT", self._plan_leg)

    def _plan_leg(self, problem: Problem) -> Plan:
        with stopwatch() as elapsed:
            status = endpoint_status(problem)
            if status is not None:
                return failed_plan(NAME, problem, status, elapsed())
            path, iterations, size = grow(problem, self.config, self.seed)
            if path is None:
                plan = failed_plan(NAME, problem, PlanStatus.FAILED, elapsed())
                plan.info.update(iterations=iterations, tree_size=size)
                return plan
            waypoints = insert_waypoints(path, self.spacing)
            info: dict[str, float | int | str] = {"iterations": iterations, "tree_size": size}
            return Plan(
                NAME,
                PlanStatus.EXACT,
                path,
                waypoints,
                polyline_length(waypoints),
                elapsed(),
                info,
            )


def make(options: PlannerOptions) -> RRTPlanner:
    """Registry factory (``options.seed``, ``options.spacing``)."""
    return RRTPlanner(seed=options.seed, spacing=options.spacing)
