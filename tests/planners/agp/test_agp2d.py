import numpy as np
from hypothesis import HealthCheck, given, settings

from backend.scene_io import SceneModel, parse_scene
from planners.agp.agp2d import AGPPlanner, Mode, kept_obstacles, make, plan_agp
from planners.exact.optimal import plan_optimal
from planners.geometry import path_is_valid, point_clearance, polyline_length
from planners.registry import PlannerOptions, make_planner
from planners.types import Plan, PlanStatus, Problem
from tests.planners.strategies import problems

H = 10.0
FAST = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def assert_valid_plan(plan: Plan, problem: Problem, spacing: float = H) -> None:
    assert plan.ok
    assert path_is_valid(plan.waypoints, problem)
    np.testing.assert_array_equal(plan.waypoints[0], problem.start)
    np.testing.assert_array_equal(plan.waypoints[-1], problem.goal)
    steps = np.linalg.norm(np.diff(plan.waypoints, axis=0), axis=1)
    assert steps.max(initial=0.0) <= spacing + 1e-9
    assert abs(plan.length - polyline_length(plan.waypoints)) < 1e-9


@FAST
@given(problems())
def test_valid_paths_clear_every_zone(problem: Problem) -> None:
    plan = plan_agp(problem, spacing=H)
    assert plan.status is not PlanStatus.START_IN_COLLISION
    if plan.ok:
        assert_valid_plan(plan, problem)
    else:  # proved blocked (the separation test) or not found: either way no path exists
        assert plan.status in (PlanStatus.FAILED, PlanStatus.INFEASIBLE)
        assert not plan_optimal(problem).ok  # AGP only fails when no path exists


@FAST
@given(problems())
def test_optimal_never_longer_than_valid_agp(problem: Problem) -> None:
    agp = plan_agp(problem)
    if agp.ok:
        best = plan_optimal(problem)
        assert best.ok
        assert best.length <= agp.length * (1 + 1e-3) + 1e-6


@settings(max_examples=30, deadline=None)
@given(problems())
def test_deterministic(problem: Problem) -> None:
    a, b = plan_agp(problem), plan_agp(problem)
    assert a.status is b.status
    np.testing.assert_array_equal(a.nodes, b.nodes)
    np.testing.assert_array_equal(a.waypoints, b.waypoints)


def test_empty_scene_is_the_straight_line() -> None:
    p = Problem.create((10, 20), (310, 420))
    plan = plan_agp(p, spacing=7.0)
    assert plan.status is PlanStatus.EXACT
    np.testing.assert_array_equal(plan.nodes, [[10, 20], [310, 420]])
    assert abs(plan.length - 500.0) < 1e-9
    assert_valid_plan(plan, p, 7.0)


def test_every_direction_around_one_circle() -> None:
    for s, g in [((100, 100), (100, 900)), ((100, 500), (900, 500)), ((900, 300), (100, 700))]:
        for order in (1, -1):
            a, b = (s, g) if order == 1 else (g, s)
            mid = (np.array(a) + np.array(b)) / 2 + 3.0
            p = Problem.create(a, b, [mid], [120.0])
            plan = plan_agp(p)
            assert plan.status is PlanStatus.EXACT
            assert_valid_plan(plan, p)
            assert len(plan.nodes) >= 3


def test_endpoint_statuses() -> None:
    p = Problem.create((0, 0), (100, 0), [(0, 0)], [10.0])
    assert plan_agp(p).status is PlanStatus.START_IN_COLLISION
    p = Problem.create((0, 0), (100, 0), [(100, 5)], [10.0])
    assert plan_agp(p).status is PlanStatus.GOAL_IN_COLLISION
    assert not np.isfinite(plan_agp(p).length)


def test_enclosed_goal_is_infeasible() -> None:
    ring = [(500 + 100 * np.cos(a), 500 + 100 * np.sin(a)) for a in np.linspace(0, 2 * np.pi, 13)]
    p = Problem.create((0, 0), (500, 500), ring, [40.0] * 13)
    assert plan_agp(p).status is PlanStatus.INFEASIBLE  # proved before the exact repairs


def test_pruned_obstacle_is_still_avoided() -> None:
    # the circle crosses the ideal line but its centre lies outside the strip α r (α = 0.5);
    # candidates are tested against every circle, so the construction stays valid
    p = Problem.create((0, 0), (1000, 0), [(500, 50)], [75.0])
    assert kept_obstacles(p, 0.5).size == 0
    plan = plan_agp(p, alpha=0.5)
    assert plan.status is PlanStatus.EXACT
    assert_valid_plan(plan, p)


def dead_end() -> Problem:
    # two overlapping circles wall off the goal side; the pruned construction runs dry
    c = [(912.8, 381.2), (610.4, 1500.4), (849.7, 159.3)]
    return Problem.create(
        (1770.6, 291.1), (794.8, 291.1), c, [118.8, 87.0, 121.2], bounds=(2000, 2000)
    )


def test_dead_end_is_repaired_by_restoring_pruned_obstacles() -> None:
    p = dead_end()
    plan = plan_agp(p, mode=Mode.FAITHFUL)
    assert plan.status is PlanStatus.REPAIRED and plan.planner == "agp-faithful"
    assert plan.info["repair"] == "restore-pruned"
    assert_valid_plan(plan, p)


def test_short_mode_repairs_a_dead_end_with_the_grid_and_is_shorter() -> None:
    p = dead_end()
    plan, faithful = plan_agp(p), plan_agp(p, mode=Mode.FAITHFUL)
    assert plan.status is PlanStatus.REPAIRED and plan.info["repair"] == "grid"
    assert_valid_plan(plan, p)
    assert plan.length < faithful.length


def test_pruning_by_projection_and_strip() -> None:
    p = Problem.create((0, 0), (1000, 0), [(-50, 0), (500, 400), (500, 500), (1100, 0)], [80.0] * 4)
    np.testing.assert_array_equal(kept_obstacles(p, 6.0), [1])  # t ∉ [0,1] and 500 > 6·80
    assert kept_obstacles(p, 7.0).tolist() == [1, 2]


def scene(inflate: float) -> SceneModel:
    return parse_scene(
        {
            "width": 2000,
            "height": 1000,
            "robot_radius": 25,
            "start": [50, 500],
            "goal": [1950, 500],
            "obstacles": [
                {"x": 500, "y": 510, "r": 50},
                {"x": 1500, "y": 490, "r": 50, "inflate": inflate},
            ],
        }
    )


def test_inflation_raises_clearance_only_near_that_obstacle() -> None:
    base_scene, inflated_scene = scene(0), scene(60)
    assert inflated_scene.to_problem().radii.tolist() == [75.0, 135.0]
    # Algorithm 3 as written: the nodes away from the inflated zone stay where they were
    base = plan_agp(base_scene.to_problem(), mode=Mode.FAITHFUL)
    fat = plan_agp(inflated_scene.to_problem(), mode=Mode.FAITHFUL)
    assert base.status is PlanStatus.EXACT and fat.status is PlanStatus.EXACT
    assert_valid_plan(fat, inflated_scene.to_problem())
    p = base_scene.to_problem()

    def clearance(plan: Plan, i: int) -> float:
        zone = slice(i, i + 1)
        return float(point_clearance(plan.waypoints, p.centers[zone], p.radii[zone]).min())

    assert clearance(fat, 1) >= 60 - 1e-6 > clearance(base, 1) + 50
    assert abs(clearance(fat, 0) - clearance(base, 0)) < 1e-9
    first_half = base.waypoints[:, 0] <= 500  # the path up to obstacle 0 is unchanged
    np.testing.assert_array_equal(fat.waypoints[: first_half.sum()], base.waypoints[first_half])
    short = plan_agp(inflated_scene.to_problem())  # the short mode keeps the margin too
    assert_valid_plan(short, inflated_scene.to_problem())
    assert clearance(short, 1) >= 60 - 1e-6 and short.length <= fat.length


def test_operator_waypoints_visited_in_order() -> None:
    via = [(300, 800), (900, 200), (1500, 800)]
    p = Problem.create((50, 50), (1950, 950), [(600, 500), (1200, 500)], [100.0, 100.0], via=via)
    plan = plan_agp(p)
    assert plan.ok
    assert_valid_plan(plan, p)
    hits = [int(np.flatnonzero(np.all(plan.waypoints == v, axis=1))[0]) for v in via]
    assert hits == sorted(hits) and hits[0] > 0


def test_via_inside_a_zone_is_reported() -> None:
    p = Problem.create((0, 0), (1000, 0), [(500, 500)], [50.0], via=[(500, 510)])
    plan = plan_agp(p)
    assert plan.status is PlanStatus.WAYPOINT_IN_COLLISION and plan.info["waypoint_index"] == 0


def test_registry_and_planner_protocol() -> None:
    planner = make_planner("agp", PlannerOptions(alpha=3.0, spacing=5.0))
    assert isinstance(planner, AGPPlanner) and planner.name == "agp"
    assert make(PlannerOptions()).alpha == 6.0
    p = Problem.create((0, 0), (100, 0))
    assert planner.plan(p).waypoints.shape == (21, 2)


def test_lean_slice_entry_agrees_with_plan_agp() -> None:
    # solve_slice (used by AGP 3D per slice) gives plan_agp's nodes and status, and leaves
    # out the optimal-planner repairs unless asked for them
    from planners.agp.agp2d import solve_slice
    from tests.planners.scenes import random_problems

    seen = set()
    for problem in random_problems(150, seed=3):
        plan = plan_agp(problem, spacing=np.inf, mode=Mode.FAITHFUL)
        if not plan.ok:
            continue
        repair = str(plan.info["repair"])
        seen.add(repair)
        cheap = solve_slice(problem, 6.0, optimal_repair=False)
        full = solve_slice(problem, 6.0, optimal_repair=True)
        assert full is not None
        assert full[2] is plan.status and full[3] == repair
        np.testing.assert_array_equal(full[0], plan.nodes)
        np.testing.assert_array_equal(full[1], plan.waypoints)
        if repair.startswith("optimal"):
            assert cheap is None
        else:
            assert cheap is not None
            np.testing.assert_array_equal(cheap[0], plan.nodes)
    assert {"none", "restore-pruned", "optimal-stretch"} <= seen
