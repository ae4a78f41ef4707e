import numpy as np
import pytest

from planners.baselines.pso import PSOConfig, PSOPlanner, constriction, optimise
from planners.geometry import path_is_valid, polyline_length
from planners.registry import PlannerOptions, make_planner
from planners.types import PlanStatus, Problem
from tests.planners.seeded_arenas import arena

SMALL = PSOConfig(particles=30, generations=25)


def test_constriction_coefficient() -> None:
    assert constriction() == pytest.approx(0.7298, abs=1e-4)


def test_deterministic_under_a_seed_and_seed_matters() -> None:
    problem = arena(20, seed=4)
    a, b = optimise(problem, SMALL, seed=7), optimise(problem, SMALL, seed=7)
    np.testing.assert_array_equal(a.waypoints, b.waypoints)
    assert a.history == b.history
    c = optimise(problem, SMALL, seed=8)
    assert not np.array_equal(a.best, c.best)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_global_best_cost_never_increases(seed: int) -> None:
    result = optimise(arena(30, seed=seed), SMALL, seed=seed)
    hist = np.array(result.history)
    assert len(hist) == SMALL.generations
    assert np.all(np.diff(hist) <= 0.0)
    assert result.cost == pytest.approx(hist[-1])


def test_waypoints_follow_the_ideal_line_in_any_direction() -> None:
    for s, e in [([500, 100], [100, 100]), ([300, 0], [300, 700]), ([900, 900], [20, 40])]:
        problem = Problem.create(s, e)
        result = optimise(problem, SMALL, seed=0)
        np.testing.assert_array_equal(result.waypoints[0], problem.start)
        np.testing.assert_array_equal(result.waypoints[-1], problem.goal)
        assert len(result.waypoints) == 50
        assert result.cost == pytest.approx(np.linalg.norm(problem.goal - problem.start))


@pytest.mark.parametrize("n", [10, 40])
def test_valid_on_seeded_arenas(n: int) -> None:
    problem = arena(n, seed=n)
    plan = make_planner("pso", PlannerOptions(seed=3)).plan(problem)
    assert plan.status is PlanStatus.EXACT
    assert path_is_valid(plan.waypoints, problem)
    assert plan.info["violation"] == 0.0
    assert np.linalg.norm(np.diff(plan.waypoints, axis=0), axis=1).max() <= 10.0 + 1e-9


def test_infeasible_result_is_reported_failed_with_its_length() -> None:
    theta = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    ring = np.stack([200 * np.cos(theta), 200 * np.sin(theta)], axis=1)
    trapped = Problem.create([0, 0], [500, 0], ring, np.full(24, 40.0))
    plan = PSOPlanner(config=SMALL).plan(trapped)
    assert plan.status is PlanStatus.FAILED and len(plan.waypoints) == 0
    assert float(plan.info["invalid_length"]) >= 500.0


def test_paper_waypoint_penalty_misses_clipped_segments() -> None:
    # A zone between two consecutive waypoints of the straight line: invisible to the paper's
    # point penalty, caught by the segment penalty.
    s, e = np.array([0.0, 0.0]), np.array([4900.0, 0.0])
    problem = Problem.create(s, e, [[50.0, 3.0]], [10.0])
    paper = optimise(problem, PSOConfig(particles=2, generations=0, segment_penalty=False), 0)
    ours = optimise(problem, PSOConfig(particles=2, generations=0), 0)  # the straight line
    assert paper.violation == 0.0 and not path_is_valid(paper.waypoints, problem)
    assert ours.violation > 0.0
    assert polyline_length(paper.waypoints) == pytest.approx(4900.0)
