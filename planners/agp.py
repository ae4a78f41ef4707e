"""Analytic Geometry-based Planner, 2D (paper Algorithm 1 "2D Analytic Geometry Planner").

AGP prunes the safety circles by projection onto the ideal line S→E and a strip of
half-width α·r_i (Eqs. 3–4), orders them by the projection parameter t, and advances nodes
across the perpendicular family using tangents to the two nearest circles (Eq. 8).  The
node construction and every choice made where Algorithm 1 is open are documented in
:mod:`planners.agp_construct`.  Waypoints are inserted with spacing h [px] (endpoints
included); operator waypoints run as sequential AGP legs (Supplementary Text,
"Modification of the AGP solution path"); per-obstacle inflation δ(i) is already part of
``Problem.radii`` (r_i' = r_i + δ(i)).

Statuses.  The construction can ``break`` early and can cut circles the strip pruned away,
so every result is validated against *all* safety zones by exact segment–circle distance:

1. ``exact``: the construction with pruning is complete and valid as it stands;
2. ``repaired``: a repair made it valid, tried in this order —
   (a) restore every pruned obstacle and rebuild; (b) re-plan only the offending stretch
   of the first construction with :func:`planners.optimal.plan_optimal`; (c) the optimal
   planner for the whole leg;
3. ``failed``: nothing valid was found; ``start_/goal_in_collision`` for endpoints inside
   a zone (planners.geometry.endpoint_status).

The output is deterministic (no randomness, stable sorts).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planners.agp_construct import Construction, construct, order_all, prune
from planners.geometry import (
    CLEARANCE_TOL,
    endpoint_status,
    insert_waypoints,
    point_clearance,
    polyline_length,
    segment_clearances,
)
from planners.registry import PlannerOptions
from planners.sequential import plan_through_via
from planners.types import FloatArray, Plan, PlanStatus, Problem, failed_plan, stopwatch

NAME = "agp"


def plan_agp(problem: Problem, *, alpha: float = 6.0, spacing: float = 10.0) -> Plan:
    """Plan S→(via…)→E with AGP 2D; see the module docstring for statuses."""
    if problem.dim != 2:
        raise ValueError("plan_agp is the 2D planner; 3D scenes need AGP 3D")
    if alpha <= 0 or spacing <= 0:
        raise ValueError("alpha and spacing must be positive")
    return plan_through_via(problem, NAME, lambda leg: _plan_leg(leg, alpha, spacing))


def kept_obstacles(problem: Problem, alpha: float = 6.0) -> np.ndarray:
    """Indices of the obstacles that survive pruning for S→E (for plots), sorted by t."""
    idx, _ = prune(problem.start, problem.goal, problem.centers, problem.radii, alpha)
    return idx


def _plan_leg(problem: Problem, alpha: float, spacing: float) -> Plan:
    with stopwatch() as elapsed:
        bad = endpoint_status(problem)
        if bad is not None:
            return failed_plan(NAME, problem, bad, elapsed())
        nodes, waypoints, status, info = _solve(problem, alpha, spacing)
        if nodes is None or waypoints is None:
            return failed_plan(NAME, problem, PlanStatus.FAILED, elapsed())
        length = polyline_length(waypoints)
    return Plan(NAME, status, nodes, waypoints, length, elapsed(), info)


Solution = tuple[FloatArray | None, FloatArray | None, PlanStatus, dict[str, float | int | str]]


def _solve(problem: Problem, alpha: float, spacing: float) -> Solution:
    s, e, c, r = problem.start, problem.goal, problem.centers, problem.radii
    idx, t = prune(s, e, c, r, alpha)
    info: dict[str, float | int | str] = {"kept": len(idx)}
    if float(np.dot(e - s, e - s)) == 0.0:
        return np.vstack([s, e]), np.vstack([s, e]), PlanStatus.EXACT, info
    first = construct(s, e, c[idx], r[idx], t, (c, r), problem.bounds)
    if _valid(first, problem):
        info["repair"] = "none"
        return first.nodes, insert_waypoints(first.nodes, spacing), PlanStatus.EXACT, info
    idx_all, t_all = order_all(s, e, c)
    restored = construct(s, e, c[idx_all], r[idx_all], t_all, (c, r), problem.bounds)
    if _valid(restored, problem):
        info["repair"] = "restore-pruned"
        return restored.nodes, insert_waypoints(restored.nodes, spacing), PlanStatus.REPAIRED, info
    return _repair_with_optimal(problem, first, spacing, info)


def _valid(result: Construction, problem: Problem) -> bool:
    if not result.complete:
        return False
    return bool(
        segment_clearances(result.nodes, problem.centers, problem.radii).min() >= -CLEARANCE_TOL
    )


def _repair_with_optimal(
    problem: Problem, first: Construction, spacing: float, info: dict[str, float | int | str]
) -> Solution:
    """Re-plan the offending stretch with the exact planner, else the whole leg."""
    try:
        from planners.optimal import plan_optimal
    except ImportError:
        return None, None, PlanStatus.FAILED, info
    stretch = _offending_stretch(first, problem)
    if stretch is not None:
        a, b = stretch
        head = first.nodes[: a + 1]
        tail = first.nodes[b:] if b < len(first.nodes) else problem.goal[None, :]
        sub = Problem(head[-1], tail[0], problem.centers, problem.radii, problem.bounds)
        mid = plan_optimal(sub, spacing=spacing)
        if mid.ok:
            v = np.vstack([head[:-1], mid.nodes, tail[1:]])
            w = np.vstack(
                [
                    insert_waypoints(head, spacing)[:-1],
                    mid.waypoints[:-1],
                    insert_waypoints(tail, spacing),
                ]
            )
            if segment_clearances(w, problem.centers, problem.radii).min() >= -CLEARANCE_TOL:
                info["repair"] = "optimal-stretch"
                return v, w, PlanStatus.REPAIRED, info
    whole = plan_optimal(problem, spacing=spacing)
    if not whole.ok:
        return None, None, PlanStatus.FAILED, info
    info["repair"] = "optimal"
    return whole.nodes, whole.waypoints, PlanStatus.REPAIRED, info


def _offending_stretch(first: Construction, problem: Problem) -> tuple[int, int] | None:
    """Node indices (a, b) bracketing every bad segment, both outside all zones.

    ``b == len(nodes)`` stands for E when the construction stopped early.
    """
    nodes = first.nodes
    if len(nodes) < 2:
        return 0, len(nodes)
    seg = segment_clearances(nodes, problem.centers, problem.radii) < -CLEARANCE_TOL
    pts_ok = point_clearance(nodes, problem.centers, problem.radii) >= -CLEARANCE_TOL
    bad = np.flatnonzero(seg)
    lo = int(bad[0]) if len(bad) else len(nodes) - 1
    hi = int(bad[-1]) + 1 if len(bad) else len(nodes)
    if not first.complete:
        hi = len(nodes)
    while lo > 0 and not pts_ok[lo]:
        lo -= 1
    while hi < len(nodes) and not pts_ok[hi]:
        hi += 1
    if lo == 0 and hi >= len(nodes):
        return None  # the stretch is the whole leg
    return lo, hi


@dataclass(frozen=True, slots=True)
class AGPPlanner:
    """AGP 2D as a :class:`planners.types.Planner`."""

    alpha: float = 6.0
    spacing: float = 10.0
    name: str = NAME

    def plan(self, problem: Problem) -> Plan:
        return plan_agp(problem, alpha=self.alpha, spacing=self.spacing)


def make(options: PlannerOptions) -> AGPPlanner:
    """Registry factory (planners.registry)."""
    return AGPPlanner(alpha=options.alpha, spacing=options.spacing)
