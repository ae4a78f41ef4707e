import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from planners.agp.agp2d import plan_agp
from planners.exact.optimal import make, plan_optimal
from planners.exact.visibility import arc_vertices, segments_free
from planners.geometry import (
    BOUNDS_TOL,
    CLEARANCE_TOL,
    path_clearance,
    path_is_valid,
    point_clearance,
    polyline_length,
    segments_blocked,
    stays_in_bounds,
)
from planners.registry import PlannerOptions, make_planner
from planners.types import FloatArray, Plan, PlanStatus, Problem
from tests.planners.strategies import problems


def tangent_arc_tangent(s: FloatArray, e: FloatArray, c: FloatArray, r: float) -> float:
    """Closed-form shortest path around one circle that blocks the segment s→e."""
    ds, de = np.linalg.norm(s - c), np.linalg.norm(e - c)
    cos_gamma = np.dot(s - c, e - c) / (ds * de)
    gamma = np.arccos(np.clip(cos_gamma, -1.0, 1.0))
    arc = gamma - np.arccos(r / ds) - np.arccos(r / de)
    return float(np.sqrt(ds**2 - r**2) + np.sqrt(de**2 - r**2) + r * arc)


def grid_shortest(problem: Problem, step: float) -> tuple[float, np.ndarray]:
    """Dense 8-connected grid Dijkstra whose edges are checked with the exact segment test."""
    pts = np.vstack([problem.start, problem.goal, problem.centers])
    pad = np.concatenate([[2 * step], problem.radii]).max() + 2 * step
    lo, hi = pts.min(axis=0) - pad, pts.max(axis=0) + pad
    xs, ys = np.arange(lo[0], hi[0], step), np.arange(lo[1], hi[1], step)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    cells = np.stack([gx.ravel(), gy.ravel()], axis=1)
    nodes = np.vstack([problem.start, problem.goal, cells])
    free = point_clearance(nodes, problem.centers, problem.radii) >= -CLEARANCE_TOL
    gi, gj = np.meshgrid(np.arange(len(xs)), np.arange(len(ys)), indexing="ij")
    ii, jj = gi.ravel(), gj.ravel()
    us, vs = [], []
    for di, dj in ((1, 0), (0, 1), (1, 1), (1, -1)):
        ni, nj = ii + di, jj + dj
        ok = (ni < len(xs)) & (nj >= 0) & (nj < len(ys))
        us.append(2 + ii[ok] * len(ys) + jj[ok])
        vs.append(2 + ni[ok] * len(ys) + nj[ok])
    for end in (0, 1):
        near = np.flatnonzero(np.linalg.norm(cells - nodes[end], axis=1) <= 1.5 * step) + 2
        us.append(np.full(len(near), end))
        vs.append(near)
    u, v = np.concatenate(us), np.concatenate(vs)
    ok = free[u] & free[v]
    u, v = u[ok], v[ok]
    blocked = segments_blocked(nodes[u], nodes[v], problem.centers, problem.radii)
    u, v = u[~blocked], v[~blocked]
    w = np.linalg.norm(nodes[u] - nodes[v], axis=1) + 1e-12
    graph = coo_matrix((w, (u, v)), shape=(len(nodes), len(nodes))).tocsr()
    dist, pred = dijkstra(graph, directed=False, indices=0, return_predecessors=True)
    if not np.isfinite(dist[1]):
        return np.inf, np.zeros((0, 2))
    path = [1]
    while path[-1] != 0:
        path.append(pred[path[-1]])
    return float(dist[1]), nodes[path[::-1]]


def assert_valid_plan(plan: Plan, problem: Problem, spacing: float = 10.0) -> None:
    assert plan.status is PlanStatus.EXACT
    w = plan.waypoints
    np.testing.assert_array_equal(w[0], problem.start)
    np.testing.assert_array_equal(w[-1], problem.goal)
    assert path_clearance(w, problem.centers, problem.radii) >= -CLEARANCE_TOL
    assert np.linalg.norm(np.diff(w, axis=0), axis=1).max(initial=0.0) <= spacing + 1e-9
    assert plan.length == pytest.approx(polyline_length(w))
    assert float(plan.info["optimum"]) <= plan.length + 1e-9


def test_empty_scene_is_the_straight_line() -> None:
    problem = Problem.create([10, 20], [310, -380])
    plan = plan_optimal(problem, spacing=7.0)
    assert_valid_plan(plan, problem, spacing=7.0)
    assert plan.length == pytest.approx(500.0)
    np.testing.assert_array_equal(plan.nodes, [[10, 20], [310, -380]])


@pytest.mark.parametrize(
    ("s", "e", "c", "r"),
    [
        ([-300, 0], [300, 0], [0, 0], 75.0),  # symmetric
        ([0, 0], [600, 40], [250, 10], 75.0),  # asymmetric, left-to-right
        ([500, 900], [480, 100], [470, 520], 120.0),  # nearly vertical, upwards
    ],
)
def test_one_circle_on_the_line_gives_the_analytic_optimum(
    s: list[int], e: list[int], c: list[int], r: float
) -> None:
    problem = Problem.create(s, e, [c], [r])
    plan = plan_optimal(problem)
    assert_valid_plan(plan, problem)
    expected = tangent_arc_tangent(problem.start, problem.goal, problem.centers[0], r)
    assert plan.info["optimum"] == pytest.approx(expected, rel=1e-12)
    assert plan.length == pytest.approx(expected, rel=2e-4)
    assert plan.length >= expected - 1e-9


def test_arc_polygon_chords_stay_outside_the_circle() -> None:
    verts = arc_vertices(np.array([3.0, -2.0]), 50.0, 0.3, -2.1, 0.1)
    start = np.array([3.0, -2.0]) + 50.0 * np.array([np.cos(0.3), np.sin(0.3)])
    end = np.array([3.0, -2.0]) + 50.0 * np.array([np.cos(-1.8), np.sin(-1.8)])
    poly = np.vstack([start, verts, end])
    clearance = path_clearance(poly, np.array([[3.0, -2.0]]), np.array([50.0]))
    assert clearance == pytest.approx(0.0, abs=1e-9)


def test_endpoint_statuses_and_no_path() -> None:
    zone = ([[0, 0]], [50.0])
    assert plan_optimal(Problem.create([10, 0], [200, 0], *zone)).status is (
        PlanStatus.START_IN_COLLISION
    )
    assert plan_optimal(Problem.create([200, 0], [5, 5], *zone)).status is (
        PlanStatus.GOAL_IN_COLLISION
    )
    theta = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    ring = np.stack([200 * np.cos(theta), 200 * np.sin(theta)], axis=1)
    trapped = Problem.create([0, 0], [500, 0], ring, np.full(24, 40.0))
    plan = plan_optimal(trapped)
    assert plan.status is PlanStatus.INFEASIBLE  # the ring is proved closed, no rebuilds
    assert not plan.ok and len(plan.waypoints) == 0
    searched = plan_optimal(trapped, prove_infeasible=False)  # the search alone finds nothing
    assert searched.status is PlanStatus.FAILED and len(searched.waypoints) == 0


def test_overlapping_wall_is_passed_around_its_ends() -> None:
    centers = [[0, -120], [0, -40], [0, 40], [0, 120]]
    problem = Problem.create([-300, 10], [300, -10], centers, [60, 60, 60, 60])
    plan = plan_optimal(problem)
    assert_valid_plan(plan, problem)
    grid_len, _ = grid_shortest(problem, 8.0)
    assert plan.length <= grid_len
    assert np.abs(plan.waypoints[:, 1]).max() >= 180 - 1e-6  # around the end of the wall


def test_via_points_are_visited_in_order() -> None:
    centers = [[200, 0], [400, 50]]
    problem = Problem.create([0, 0], [600, 0], centers, [60, 60], via=[[300, 200], [500, -150]])
    plan = plan_optimal(problem)
    assert plan.status is PlanStatus.EXACT
    hits = [int(np.flatnonzero(np.all(plan.waypoints == v, axis=1))[0]) for v in problem.via]
    assert hits == sorted(hits)
    assert path_is_valid(plan.waypoints, problem)


def test_deterministic_and_registered() -> None:
    rng = np.random.default_rng(3)
    problem = Problem.create([60, 60], [1940, 1940], rng.uniform(0, 2000, (40, 2)), np.full(40, 75))
    a, b = plan_optimal(problem), make(PlannerOptions()).plan(problem)
    np.testing.assert_array_equal(a.waypoints, b.waypoints)
    assert a.length == b.length
    assert make_planner("optimal").name == "optimal"


def test_rejects_3d() -> None:
    with pytest.raises(ValueError, match="2D"):
        plan_optimal(Problem.create([0, 0, 0], [1, 1, 1]))


coord = st.floats(0, 400, allow_nan=False)
point = st.tuples(coord, coord)


@st.composite
def scenes(draw: st.DrawFn) -> Problem:
    n = draw(st.integers(0, 10))
    centers = draw(st.lists(point, min_size=n, max_size=n))
    radii = draw(st.lists(st.floats(5, 80), min_size=n, max_size=n))
    if n and draw(st.booleans()):  # a near-twin zone: deep overlaps and tiny notches
        offset = draw(st.tuples(st.floats(-3, 3), st.floats(-3, 3)))
        centers.append((centers[0][0] + offset[0], centers[0][1] + offset[1]))
        radii.append(radii[0] + draw(st.floats(-1, 1)))
    s = draw(point)
    kind = draw(st.sampled_from(["free", "vertical", "horizontal"]))
    e = draw(point)
    if kind == "vertical":
        e = (s[0], e[1])
    elif kind == "horizontal":
        e = (e[0], s[1])
    problem = Problem.create(s, e, np.reshape(centers, (-1, 2)), radii)
    ends = np.stack([problem.start, problem.goal])
    assume(point_clearance(ends, problem.centers, problem.radii).min() > 0)
    return problem


@settings(max_examples=40, deadline=None)
@given(scenes())
def test_never_longer_than_a_dense_grid_path(problem: Problem) -> None:
    plan = plan_optimal(problem)
    grid_len, grid_path = grid_shortest(problem, 10.0)
    if not np.isfinite(grid_len):
        assert plan.status in (PlanStatus.EXACT, PlanStatus.FAILED)
        if plan.ok:
            assert_valid_plan(plan, problem)
        return
    assert path_is_valid(grid_path, problem)
    assert_valid_plan(plan, problem)
    assert plan.length <= grid_len + 1e-9


@settings(max_examples=80, deadline=None)
@given(scenes(), st.lists(point, min_size=1, max_size=20))
def test_never_longer_than_any_valid_detour(
    problem: Problem, detours: list[tuple[float, float]]
) -> None:
    plan = plan_optimal(problem)
    for p in detours:
        path = np.vstack([problem.start, p, problem.goal])
        if path_is_valid(path, problem):
            assert plan.ok
            assert plan.length <= polyline_length(path) * (1 + 1e-9)
    if plan.ok:
        assert_valid_plan(plan, problem)
        again = plan_optimal(problem)
        np.testing.assert_array_equal(plan.waypoints, again.waypoints)


def test_fast_segment_test_matches_geometry() -> None:
    rng = np.random.default_rng(5)
    centers, radii = rng.uniform(0, 100, (30, 2)), rng.uniform(1, 15, 30)
    a = rng.uniform(-10, 110, (400, 2))
    b = np.where(rng.random((400, 1)) < 0.1, a, rng.uniform(-10, 110, (400, 2)))
    expected = ~segments_blocked(a, b, centers, radii)
    np.testing.assert_array_equal(segments_free(a, b, centers, radii), expected)


def test_notch_between_nearly_concentric_zones_is_bridged() -> None:
    # Regression: arcs ending within the polygon bulge of the other zone must stay usable.
    problem = Problem.create([50, 50], [1231, 50], [[1163, 50], [1164, 50]], [64, 64])
    plan = plan_optimal(problem)
    assert_valid_plan(plan, problem)
    grid_len, _ = grid_shortest(problem, 4.0)
    assert plan.length <= grid_len


def test_bounds_close_the_gap_between_a_circle_and_the_border() -> None:
    # the circle crosses the top border, so the short way over it leaves the frame
    box = (400.0, 300.0)
    problem = Problem.create([100, 25], [300, 25], [[200, 40]], [60], bounds=box)
    plan = plan_optimal(problem)
    assert_valid_plan(plan, problem)
    assert plan.waypoints[:, 1].min() >= 0.0 - BOUNDS_TOL
    assert plan.waypoints[:, 1].max() >= 100.0 - 1e-6  # around the bottom of the circle
    # without bounds the path goes over the top, outside the frame
    free = plan_optimal(Problem.create([100, 25], [300, 25], [[200, 40]], [60]))
    assert free.waypoints[:, 1].min() < -19.0
    assert free.length < plan.length


def test_a_circle_touching_both_borders_blocks_a_bounded_corridor() -> None:
    problem = Problem.create([50, 100], [350, 100], [[200, 100]], [100.5], bounds=(400, 200))
    assert plan_optimal(problem).status is PlanStatus.FAILED


@settings(max_examples=60, deadline=None)
@given(problems(max_circles=40))
def test_agp_family_and_optimal_stay_in_bounds(problem: Problem) -> None:
    for plan in (plan_optimal(problem), plan_agp(problem)):
        if plan.ok:
            assert stays_in_bounds(plan.waypoints, problem), plan.planner
