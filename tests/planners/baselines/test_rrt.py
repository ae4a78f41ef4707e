import numpy as np
import pytest

from planners.baselines.rrt import RRTConfig, RRTPlanner, grow, sampling_box
from planners.geometry import path_is_valid
from planners.registry import PlannerOptions, make_planner
from planners.types import PlanStatus, Problem
from tests.planners.seeded_arenas import arena


@pytest.mark.parametrize(("n", "seed"), [(10, 0), (30, 1), (60, 2)])
def test_valid_paths_with_edges_within_the_step(n: int, seed: int) -> None:
    problem = arena(n, seed=n)
    plan = make_planner("rrt", PlannerOptions(seed=seed)).plan(problem)
    assert plan.status is PlanStatus.EXACT
    assert path_is_valid(plan.waypoints, problem)
    edges = np.linalg.norm(np.diff(plan.nodes, axis=0), axis=1)
    assert edges.max() <= 50.0 + 1e-9
    lo, hi = sampling_box(problem)
    assert np.all((plan.nodes >= lo) & (plan.nodes <= hi))
    assert np.linalg.norm(np.diff(plan.waypoints, axis=0), axis=1).max() <= 10.0 + 1e-9


def test_step_and_tolerance_are_parameters() -> None:
    problem = arena(20, seed=5)
    cfg = RRTConfig(step=20.0, goal_tolerance=30.0)
    path, iterations, size = grow(problem, cfg, seed=1)
    assert path is not None and iterations >= size - 1
    edges = np.linalg.norm(np.diff(path, axis=0), axis=1)
    assert edges[:-1].max() <= 20.0 + 1e-9 and edges[-1] <= 30.0 + 1e-9


def test_seeded_and_deterministic() -> None:
    problem = arena(30, seed=3)
    a = RRTPlanner(seed=11).plan(problem)
    b = RRTPlanner(seed=11).plan(problem)
    c = RRTPlanner(seed=12).plan(problem)
    np.testing.assert_array_equal(a.waypoints, b.waypoints)
    assert not np.array_equal(a.nodes, c.nodes)


def test_statuses() -> None:
    zone = ([[200, 200]], [60.0])
    bounds = [400, 400]
    assert RRTPlanner().plan(Problem.create([200, 210], [0, 0], *zone, bounds)).status is (
        PlanStatus.START_IN_COLLISION
    )
    theta = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    ring = np.stack([200 * np.cos(theta), 200 * np.sin(theta)], axis=1)
    trapped = Problem.create([0, 0], [500, 0], ring, np.full(24, 40.0))
    plan = RRTPlanner(config=RRTConfig(max_iterations=300)).plan(trapped)
    assert plan.status is PlanStatus.FAILED and plan.info["iterations"] == 300
