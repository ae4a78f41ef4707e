"""Operator waypoints: plan S→w1→…→wn→E as consecutive legs (paper, Supplementary Text,
"Modification of the AGP solution path") and join the legs into one :class:`Plan`."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

import numpy as np

from planners.geometry import CLEARANCE_TOL, point_clearance, polyline_length
from planners.types import Plan, PlanStatus, Problem, failed_plan, stopwatch

LegPlanner = Callable[[Problem], Plan]


def legs(problem: Problem) -> list[Problem]:
    """Split a problem with ``via`` points into via-free problems, one per leg."""
    points = np.vstack([problem.start[None, :], problem.via, problem.goal[None, :]])
    empty = np.zeros((0, problem.dim))
    return [
        Problem(points[k], points[k + 1], problem.centers, problem.radii, problem.bounds, empty)
        for k in range(len(points) - 1)
    ]


def _join(parts: list[np.ndarray]) -> np.ndarray:
    """Concatenate polylines whose ends coincide, dropping the repeated junction points."""
    return np.vstack([parts[0]] + [p[1:] for p in parts[1:]])


def plan_through_via(problem: Problem, name: str, plan_leg: LegPlanner) -> Plan:
    """Run ``plan_leg`` on every leg; the result is EXACT only if every leg is EXACT.

    Endpoints are checked first, in visiting order: START_IN_COLLISION, then
    WAYPOINT_IN_COLLISION for the first operator waypoint strictly inside a zone (its 0-based
    index in ``info["waypoint_index"]``), then GOAL_IN_COLLISION.  Otherwise a failing leg
    fails the whole plan with that leg's status and ``info["leg"]``.
    """
    if len(problem.via) == 0:
        return plan_leg(problem)
    with stopwatch() as elapsed:
        inside = _first_waypoint_inside(problem)
        if inside is not None:
            plan = failed_plan(name, problem, PlanStatus.WAYPOINT_IN_COLLISION, elapsed())
            return replace(plan, info={"waypoint_index": inside})
        results = []
        for k, leg in enumerate(legs(problem)):
            result = plan_leg(leg)
            if not result.ok:  # later legs cannot rescue the plan
                plan = failed_plan(name, problem, result.status, elapsed())
                return replace(plan, info={**result.info, "leg": k})
            results.append(result)
        waypoints = _join([r.waypoints for r in results])
        nodes = _join([r.nodes for r in results])
        status = (
            PlanStatus.EXACT
            if all(r.status is PlanStatus.EXACT for r in results)
            else PlanStatus.REPAIRED
        )
        length = polyline_length(waypoints)
    return Plan(name, status, nodes, waypoints, length, elapsed())


def _first_waypoint_inside(problem: Problem) -> int | None:
    """Index of the first via point strictly inside a zone, when start is clear (a start in
    collision is the first leg's own START_IN_COLLISION)."""
    if len(problem.centers) == 0:
        return None
    points = np.vstack([problem.start[None, :], problem.via])
    bad = np.flatnonzero(point_clearance(points, problem.centers, problem.radii) < -CLEARANCE_TOL)
    if len(bad) == 0 or bad[0] == 0:
        return None
    return int(bad[0]) - 1


def plan_2d(problem: Problem, name: str, label: str, plan_leg: LegPlanner) -> Plan:
    """:func:`plan_through_via` for planners that only work in the plane (the baselines);
    ``label`` names the planner in the error raised for a 3D problem."""
    if problem.dim != 2:
        raise ValueError(f"the {label} planner supports 2D scenes only")
    return plan_through_via(problem, name, plan_leg)
