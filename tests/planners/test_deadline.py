"""``plan_until``: AGP 2D and the exact planner stop at a termination condition with TIMEOUT,
never with a partial or invalid path, and a deadline that never expires changes nothing.

No timing here: an expired :class:`Deadline`, one that never expires, and a fake clock that
counts the planner's checkpoints (so the deadline falls at every possible point of a run).
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from planners.agp.agp2d import AGPPlanner
from planners.exact.optimal import OptimalPlanner
from planners.geometry import path_is_valid
from planners.types import BudgetedPlanner, Deadline, Plan, PlanStatus, Problem
from tests.planners.strategies import problems

PLANNERS = (AGPPlanner(), OptimalPlanner())
EXPIRED = Deadline(-math.inf)
NEVER = Deadline(math.inf)


class Ticks:
    """A fake clock: each reading is one tick later, so ``Deadline(k, clock)`` expires at
    the planner's (k + 1)-th checkpoint."""

    def __init__(self) -> None:
        self.now = -1

    def __call__(self) -> float:
        self.now += 1
        return float(self.now)


def same(a: Plan, b: Plan) -> bool:
    return (
        a.status is b.status
        and np.array_equal(a.waypoints, b.waypoints)
        and np.array_equal(a.nodes, b.nodes)
    )


def crowded() -> Problem:
    """A 60-zone scene whose straight line is blocked (AGP constructs, may repair)."""
    rng = np.random.default_rng(7)
    centers = rng.uniform(100.0, 1900.0, (60, 2))
    keep = np.linalg.norm(centers - [1000.0, 1000.0], axis=1) > 0.0
    radii = rng.uniform(40.0, 110.0, int(keep.sum()))
    ends = np.array([[60.0, 1000.0], [1940.0, 1000.0]])
    free = np.linalg.norm(centers[keep][:, None] - ends[None], axis=2).min(axis=1) > radii + 1
    return Problem.create(ends[0], ends[1], centers[keep][free], radii[free], (2000.0, 2000.0))


def test_both_planners_are_budgeted() -> None:
    for planner in PLANNERS:
        assert isinstance(planner, BudgetedPlanner)


def test_an_expired_deadline_gives_timeout_and_no_path() -> None:
    p = crowded()
    for planner in PLANNERS:
        plan = planner.plan_until(p, EXPIRED)
        assert plan.status is PlanStatus.TIMEOUT and not plan.ok
        assert len(plan.waypoints) == 0 and not math.isfinite(plan.length)


def test_an_expired_deadline_still_reports_endpoint_collisions_and_straight_lines() -> None:
    inside = Problem.create((0, 0), (500, 0), [(0.0, 0.0)], [50.0])
    open_line = Problem.create((0, 0), (500, 0), [(250.0, 300.0)], [50.0])
    for planner in PLANNERS:
        assert planner.plan_until(inside, EXPIRED).status is PlanStatus.START_IN_COLLISION
    # the exact planner answers a free straight line before any search
    assert OptimalPlanner().plan_until(open_line, EXPIRED).status is PlanStatus.EXACT


def test_a_generous_deadline_gives_the_same_plan() -> None:
    p = crowded()
    for planner in PLANNERS:
        assert same(planner.plan_until(p, NEVER), planner.plan(p))
        assert same(planner.plan_until(p, Deadline.after_ms(60_000.0)), planner.plan(p))


def test_a_timeout_in_any_leg_of_a_waypoint_tour_is_the_tour_timeout() -> None:
    p = crowded()
    tour = Problem.create(p.start, p.goal, p.centers, p.radii, p.bounds, via=[(1000.0, 40.0)])
    for planner in PLANNERS:
        assert planner.plan_until(tour, EXPIRED).status is PlanStatus.TIMEOUT
        assert same(planner.plan_until(tour, NEVER), planner.plan(tour))


@settings(max_examples=40, deadline=None)
@given(problems(max_circles=40), st.integers(0, 400), st.sampled_from(PLANNERS))
def test_a_deadline_at_any_checkpoint_gives_timeout_or_the_unbudgeted_plan(
    problem: Problem, ticks: int, planner: AGPPlanner | OptimalPlanner
) -> None:
    full = planner.plan(problem)
    plan = planner.plan_until(problem, Deadline(float(ticks), Ticks()))
    if plan.status is PlanStatus.TIMEOUT:
        assert len(plan.waypoints) == 0
    else:
        assert same(plan, full)
    if plan.ok:
        assert path_is_valid(plan.waypoints, problem)
