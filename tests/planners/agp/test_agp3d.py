import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from planners.agp.agp2d import plan_agp
from planners.agp.agp3d import (
    blocking,
    detour_bounds,
    lift,
    make,
    plan_agp3d,
    slice_problem,
    slice_spheres,
)
from planners.geometry import (
    CLEARANCE_TOL,
    path_clearance,
    path_is_valid,
    point_clearance,
    segment_distances,
)
from planners.registry import PlannerOptions
from planners.types import Plan, PlanStatus, Problem

S, E = np.zeros(3), np.array([1000.0, 0.0, 0.0])


def exact_clearance(points: np.ndarray, problem: Problem) -> float:
    """Independent segment–sphere check: min over segments and spheres of dist − r."""
    d = segment_distances(points[:-1], points[1:], problem.centers) - problem.radii[None, :]
    return float(d.min())


def assert_honest(plan: Plan, problem: Problem, spacing: float = 10.0) -> None:
    assert plan.ok
    assert np.allclose(plan.waypoints[0], problem.start)
    assert np.allclose(plan.waypoints[-1], problem.goal)
    assert path_is_valid(plan.waypoints, problem)
    if len(problem.centers):
        assert exact_clearance(plan.waypoints, problem) >= -CLEARANCE_TOL
    steps = np.linalg.norm(np.diff(plan.waypoints, axis=0), axis=1)
    assert steps.max() <= spacing + 1e-9
    assert plan.length == pytest.approx(steps.sum())


def test_empty_scene_is_the_straight_line() -> None:
    problem = Problem.create(S, E, np.zeros((0, 3)), [])
    plan = plan_agp3d(problem)
    assert plan.status is PlanStatus.EXACT
    assert plan.length == pytest.approx(1000.0)
    assert_honest(plan, problem)
    # every waypoint lies on the segment S→E
    assert np.allclose(plan.waypoints[:, 1:], 0.0)


def test_sphere_on_the_line_forces_a_detour() -> None:
    problem = Problem.create(S, E, [[500.0, 0.0, 0.0]], [100.0])
    plan = plan_agp3d(problem)
    assert_honest(plan, problem)
    # the optimal detour around one sphere: tangent + arc + tangent (any great-circle plane)
    ds = np.hypot(500.0, 0.0)
    tangent = np.sqrt(ds**2 - 100.0**2)
    arc = 100.0 * (np.pi - 2 * np.arccos(100.0 / ds))
    assert plan.length >= 2 * tangent + arc - 1e-6
    assert plan.length <= 1.05 * (2 * tangent + arc)
    assert np.abs(plan.waypoints[:, 1:]).max() >= 100.0 - 1e-6


def test_lifted_waypoints_lie_on_the_chosen_plane() -> None:
    rng = np.random.default_rng(3)
    centres = np.column_stack([rng.uniform(150, 850, 25), rng.uniform(-150, 150, (25, 2))])
    problem = Problem.create(S, E, centres, rng.uniform(30, 70, 25))
    plan = plan_agp3d(problem, n_planes=8)
    assert_honest(plan, problem)
    sl = slice_spheres(problem, 8)
    i = int(plan.info["plane"])
    for pts in (plan.nodes, plan.waypoints):
        assert np.abs((pts - S) @ sl.normal[i]).max() < 1e-9
    # the slice basis is orthonormal and contains d̂
    assert np.allclose(sl.e2 @ sl.e1, 0.0)
    assert np.allclose(np.linalg.norm(sl.e2, axis=1), 1.0)
    assert np.allclose(sl.normal @ sl.e1, 0.0)


def test_slice_circles_match_the_spheres() -> None:
    """In-plane clearance to the circle and 3D clearance to its sphere have the same sign."""
    rng = np.random.default_rng(5)
    centres = rng.uniform(-200, 200, (30, 3)) + [500, 0, 0]
    problem = Problem.create(S, E, centres, rng.uniform(20, 90, 30))
    sl = slice_spheres(problem, 6)
    uv = rng.uniform([-100, -300], [1100, 300], (400, 2))
    for i in range(6):
        sub = slice_problem(sl, i, span_filter=False)
        inside_2d = point_clearance(uv, sub.centers, sub.radii) < 0
        inside_3d = point_clearance(lift(sl, i, uv, S), problem.centers, problem.radii) < 0
        assert np.array_equal(inside_2d, inside_3d)


def funnel_problem() -> Problem:
    """A ring of spheres just behind S (u < 0, outside the paper's span) pinching the
    start, plus a big sphere on the line: every span-filtered slice path grazes the ring."""
    psi = 2 * np.pi * np.arange(16) / 16
    ring = np.column_stack([np.full(16, -1.0), 60 * np.cos(psi), 60 * np.sin(psi)])
    centres = np.vstack([ring, [[500.0, 0.0, 0.0]]])
    return Problem.create(S, E, centres, np.r_[np.full(16, 59.5), 150.0])


def test_span_filter_miss_is_repaired_in_3d() -> None:
    problem = funnel_problem()
    sl = slice_spheres(problem, 16)
    paper = [
        plan_agp(slice_problem(sl, i, span_filter=True), alpha=6.0, spacing=10.0) for i in range(16)
    ]
    lifted = [lift(sl, i, p.waypoints, S) for i, p in enumerate(paper) if p.ok]
    assert lifted and all(path_clearance(w, problem.centers, problem.radii) < 0 for w in lifted)
    plan = plan_agp3d(problem)
    assert plan.status is PlanStatus.REPAIRED
    assert plan.info["repair"] == "all-circles"
    assert_honest(plan, problem)


def test_detour_bound_never_exceeds_the_planned_length() -> None:
    problem = Problem.create(S, E, [[500.0, 30.0, -20.0], [700.0, -40.0, 10.0]], [90.0, 60.0])
    sl = slice_spheres(problem, 16)
    assert blocking(problem).tolist() == [0, 1]
    bounds = detour_bounds(sl, blocking(problem))
    for i in range(16):
        p = plan_agp(slice_problem(sl, i, span_filter=False), spacing=10.0)
        assert p.ok and p.length >= bounds[i] - 1e-6
    assert bounds.min() > 1000.0


def test_endpoints_in_collision_and_via_points() -> None:
    inside = Problem.create(S, E, [[0.0, 5.0, 0.0]], [20.0])
    assert plan_agp3d(inside).status is PlanStatus.START_IN_COLLISION
    reverse = Problem.create(E, S, [[0.0, 5.0, 0.0]], [20.0])
    assert plan_agp3d(reverse).status is PlanStatus.GOAL_IN_COLLISION
    via = Problem.create(S, E, [[500.0, 0.0, 0.0]], [80.0], via=[[300.0, 200.0, 100.0]])
    plan = plan_agp3d(via)
    assert_honest(plan, via)
    assert np.min(np.linalg.norm(plan.waypoints - via.via[0], axis=1)) < 1e-9


def test_registry_factory_and_dimension_check() -> None:
    planner = make(PlannerOptions(spacing=5.0))
    problem = Problem.create(S, E, [[500.0, 0.0, 0.0]], [100.0])
    plan = planner.plan(problem)
    assert plan.planner == "agp3d"
    assert_honest(plan, problem, spacing=5.0)
    with pytest.raises(ValueError):
        plan_agp3d(Problem.create([0, 0], [1, 1]))


coord = st.floats(-400.0, 400.0, allow_nan=False, allow_infinity=False)
point = st.tuples(coord, coord, coord).map(np.array)
axes = st.sampled_from([np.eye(3)[k] * sign for k in range(3) for sign in (1.0, -1.0)])


@st.composite
def scenes(draw: st.DrawFn, axis_aligned: bool = False) -> Problem:
    start = draw(point)
    along = draw(axes) * draw(st.floats(100.0, 800.0))
    goal = start + along if axis_aligned else draw(point)
    m = draw(st.integers(0, 12))
    centres = [draw(point) for _ in range(m)]
    # bias some spheres onto the segment so that detours are common
    on_line = draw(st.lists(st.floats(0.1, 0.9), max_size=3))
    centres += [start + t * (goal - start) for t in on_line]
    radii = [draw(st.floats(5.0, 120.0)) for _ in centres]
    problem = Problem.create(start, goal, np.reshape(centres, (-1, 3)), radii)
    assume(np.linalg.norm(goal - start) > 1.0)
    ends = point_clearance(np.stack([start, goal]), problem.centers, problem.radii)
    assume(ends.min() > 1e-3)
    return problem


def check_honest_and_deterministic(problem: Problem, n_planes: int) -> None:
    plan = plan_agp3d(problem, n_planes=n_planes)
    again = plan_agp3d(problem, n_planes=n_planes)
    assert plan.status is again.status
    assert np.array_equal(plan.waypoints, again.waypoints)
    if plan.ok:
        assert_honest(plan, problem)
    else:
        assert plan.status is PlanStatus.FAILED and len(plan.waypoints) == 0


PROPERTY = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@PROPERTY
@given(scenes(), st.sampled_from([1, 4, 8, 16]))
def test_property_valid_in_3d(problem: Problem, n_planes: int) -> None:
    check_honest_and_deterministic(problem, n_planes)


@PROPERTY
@given(scenes(axis_aligned=True), st.sampled_from([4, 8]))
def test_property_axis_aligned_and_reversed(problem: Problem, n_planes: int) -> None:
    check_honest_and_deterministic(problem, n_planes)
    reverse = Problem.create(problem.goal, problem.start, problem.centers, problem.radii)
    check_honest_and_deterministic(reverse, n_planes)


def test_optimal_repairs_only_when_no_plane_succeeds_cheaply() -> None:
    # a crowded corridor scene whose single plane needs AGP 2D's optimal-planner repair:
    # the first (cheap) pass finds nothing, the second pass repairs, honestly
    from tests.planners.scenes import sphere_scene

    problem = sphere_scene(60, 60008, "corridor")
    plan = plan_agp3d(problem, n_planes=1)
    assert plan.status is PlanStatus.REPAIRED and plan.info["optimal_pass"] == 1
    assert_honest(plan, problem)
    # with more planes some plane succeeds without it, and that plan is honest too
    more = plan_agp3d(problem, n_planes=16)
    assert more.info["optimal_pass"] == 0
    assert_honest(more, problem)
