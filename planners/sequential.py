"""Operator waypoints: plan S→w1→…→wn→E as consecutive legs (paper, Supplementary Text,
"Modification of the AGP solution path") and join the legs into one :class:`Plan`."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from planners.geometry import polyline_length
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

    A failing leg fails the whole plan with that leg's status (a via point inside a zone
    is reported as GOAL_IN_COLLISION of its leg, START_ of the next).
    """
    if len(problem.via) == 0:
        return plan_leg(problem)
    with stopwatch() as elapsed:
        results = [plan_leg(leg) for leg in legs(problem)]
        bad = next((r for r in results if not r.ok), None)
        if bad is not None:
            return failed_plan(name, problem, bad.status, elapsed())
        waypoints = _join([r.waypoints for r in results])
        nodes = _join([r.nodes for r in results])
        status = (
            PlanStatus.EXACT
            if all(r.status is PlanStatus.EXACT for r in results)
            else PlanStatus.REPAIRED
        )
        length = polyline_length(waypoints)
    return Plan(name, status, nodes, waypoints, length, elapsed())


def plan_2d(problem: Problem, name: str, label: str, plan_leg: LegPlanner) -> Plan:
    """:func:`plan_through_via` for planners that only work in the plane (the baselines);
    ``label`` names the planner in the error raised for a 3D problem."""
    if problem.dim != 2:
        raise ValueError(f"the {label} planner supports 2D scenes only")
    return plan_through_via(problem, name, plan_leg)
