import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings

from planners.agp.agp2d import plan_agp
from planners.agp.refined import AGPRefinedPlanner, make, plan_agp_refined
from planners.exact.optimal import plan_optimal
from planners.registry import PlannerOptions, make_planner
from planners.types import PlanStatus, Problem
from tests.planners.agp.test_agp2d import assert_valid_plan
from tests.planners.scenes import ARENA_COUNTS, paper_arena
from tests.planners.strategies import problems

FAST = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@FAST
@given(problems())
def test_refined_is_valid_and_never_longer_than_agp(problem):
    agp = plan_agp(problem)
    refined = plan_agp_refined(problem)
    assert refined.status is agp.status
    if agp.ok:
        assert_valid_plan(refined, problem)
        assert refined.length <= agp.length + 1e-9
        assert plan_optimal(problem).length <= refined.length * (1 + 1e-3) + 1e-6


@settings(max_examples=15, deadline=None)
@given(problems(max_circles=40))
def test_refined_is_deterministic(problem):
    a, b = plan_agp_refined(problem), plan_agp_refined(problem)
    np.testing.assert_array_equal(a.waypoints, b.waypoints)


def test_one_circle_gives_tangent_arc_tangent():
    r, d = 100.0, 500.0
    p = Problem.create((0, 0), (2 * d, 0), [(d, 0)], [r])
    plan = plan_agp_refined(p)
    assert plan.status is PlanStatus.EXACT
    assert_valid_plan(plan, p)
    analytic = 2 * np.sqrt(d**2 - r**2) + r * (np.pi - 2 * np.arccos(r / d))
    assert analytic - 1e-9 <= plan.length <= analytic * (1 + 1e-3)
    assert plan.length < plan_agp(p).length


@pytest.mark.parametrize("count", ARENA_COUNTS)
def test_within_one_percent_of_optimum_on_paper_arenas(count):
    problem = paper_arena(count)
    refined = plan_agp_refined(problem)
    assert_valid_plan(refined, problem)
    assert refined.length <= 1.01 * plan_optimal(problem).length


def test_via_and_failure_pass_through():
    p = Problem.create((0, 0), (1000, 0), [(500, 0)], [100.0], via=[(500, 300)])
    plan = plan_agp_refined(p)
    assert plan.ok and plan.planner == "agp-refined"
    assert np.any(np.all(plan.waypoints == [500, 300], axis=1))
    bad = Problem.create((0, 0), (1000, 0), [(0, 0)], [10.0])
    assert plan_agp_refined(bad).status is PlanStatus.START_IN_COLLISION


def test_registry():
    planner = make_planner("agp-refined", PlannerOptions(spacing=4.0))
    assert isinstance(planner, AGPRefinedPlanner) and planner.name == "agp-refined"
    assert make(PlannerOptions()).spacing == 10.0
