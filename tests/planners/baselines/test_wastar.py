import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from planners.baselines.wastar import WAStarPlanner, build_grid, weighted_astar
from planners.exact.optimal import plan_optimal
from planners.geometry import CLEARANCE_TOL, path_clearance, path_is_valid
from planners.registry import PlannerOptions, make_planner
from planners.types import PlanStatus, Problem
from tests.planners.seeded_arenas import arena


def grid_dijkstra(free: np.ndarray, start: tuple[int, int], goal: tuple[int, int]) -> float:
    """Reference: scipy Dijkstra over the same 8-connected grid (costs 1 and √2)."""
    nx, ny = free.shape
    gi, gj = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    i, j = gi.ravel(), gj.ravel()
    us, vs, ws = [], [], []
    for di, dj in ((1, 0), (0, 1), (1, 1), (1, -1)):
        a, b = i + di, j + dj
        ok = (a < nx) & (b >= 0) & (b < ny)
        ok[ok] &= free[i[ok], j[ok]] & free[a[ok], b[ok]]
        us.append(i[ok] * ny + j[ok])
        vs.append(a[ok] * ny + b[ok])
        ws.append(np.full(ok.sum(), math.hypot(di, dj)))
    graph = coo_matrix(
        (np.concatenate(ws), (np.concatenate(us), np.concatenate(vs))), shape=(nx * ny,) * 2
    ).tocsr()
    dist = dijkstra(graph, directed=False, indices=start[0] * ny + start[1])
    return float(dist[goal[0] * ny + goal[1]])


@settings(max_examples=60, deadline=None)
@given(
    st.integers(2, 14),
    st.integers(2, 14),
    st.floats(0.0, 0.45),
    st.integers(0, 2**31 - 1),
)
def test_w1_equals_grid_dijkstra(nx: int, ny: int, density: float, seed: int) -> None:
    rng = np.random.default_rng(seed)
    free = rng.random((nx, ny)) >= density
    start = (int(rng.integers(nx)), int(rng.integers(ny)))
    goal = (int(rng.integers(nx)), int(rng.integers(ny)))
    free[start] = free[goal] = True
    cells, cost = weighted_astar(free, start, goal, weight=1.0)
    expected = grid_dijkstra(free, start, goal)
    assert cost == pytest.approx(expected, abs=1e-9) if np.isfinite(expected) else cost == math.inf
    if cells:
        steps = np.abs(np.diff(np.array(cells), axis=0))
        assert steps.max(initial=0) <= 1 and all(free[c] for c in cells)
        assert sum(math.hypot(*s) for s in steps) == pytest.approx(cost)
        _, weighted = weighted_astar(free, start, goal, weight=1.5)
        assert cost - 1e-9 <= weighted <= 1.5 * cost + 1e-9


def test_occupancy_uses_the_chord_safe_radius() -> None:
    problem = Problem.create([0, 0], [400, 300], [[150, 120], [260, 200]], [75, 40])
    grid = build_grid(problem, 10.0)
    nx, ny = grid.free.shape
    ij = np.stack(np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij"), -1).reshape(-1, 2)
    centres = grid.centre(ij)
    d2 = ((centres[:, None, :] - problem.centers[None]) ** 2).sum(-1)
    expected = np.all(d2 > problem.radii**2 + 50.0, axis=1).reshape(nx, ny)
    np.testing.assert_array_equal(grid.free, expected)


@pytest.mark.parametrize("n", [10, 30, 60])
def test_valid_on_seeded_arenas_and_not_shorter_than_optimal(n: int) -> None:
    problem = arena(n, seed=n)
    plan = make_planner("wastar", PlannerOptions()).plan(problem)
    assert plan.status is PlanStatus.EXACT
    assert path_is_valid(plan.waypoints, problem)
    assert path_clearance(plan.waypoints, problem.centers, problem.radii) >= -CLEARANCE_TOL
    assert np.linalg.norm(np.diff(plan.waypoints, axis=0), axis=1).max() <= 10.0 + 1e-9
    assert plan.length >= float(plan_optimal(problem).info["optimum"]) - 1e-9
    again = make_planner("wastar", PlannerOptions()).plan(problem)
    np.testing.assert_array_equal(plan.waypoints, again.waypoints)


def test_any_direction_and_statuses() -> None:
    zone = ([[200, 200]], [60.0])
    for s, e in [([400, 210], [0, 190]), ([200, 0], [200, 400]), ([0, 200], [400, 200])]:
        problem = Problem.create(s, e, *zone)
        plan = WAStarPlanner(cell=5.0).plan(problem)
        assert plan.status is PlanStatus.EXACT and path_is_valid(plan.waypoints, problem)
    assert WAStarPlanner().plan(Problem.create([200, 210], [0, 0], *zone)).status is (
        PlanStatus.START_IN_COLLISION
    )
    assert WAStarPlanner().plan(Problem.create([0, 0], [190, 200], *zone)).status is (
        PlanStatus.GOAL_IN_COLLISION
    )
    theta = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    ring = np.stack([200 * np.cos(theta), 200 * np.sin(theta)], axis=1)
    trapped = Problem.create([0, 0], [500, 0], ring, np.full(24, 40.0))
    assert WAStarPlanner().plan(trapped).status is PlanStatus.FAILED
