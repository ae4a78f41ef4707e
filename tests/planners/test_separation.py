"""The exact infeasibility test: chains of overlapping zones that cut start from goal."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from planners.exact.optimal import OptimalPlanner
from planners.geometry import CLEARANCE_TOL, path_is_valid
from planners.registry import make_planner
from planners.separation import SHRINK, blocked_leg, blocked_leg_reference, proves_infeasible
from planners.types import PlanStatus, Problem
from tests.planners.scenes import random_problems

FRAME = (1000.0, 600.0)
SEARCH_ONLY = OptimalPlanner(prove_infeasible=False)  # the exact search, without this test


def column(
    x: float, ys: list[float], r: float = 40.0
) -> tuple[list[tuple[float, float]], list[float]]:
    return [(x, y) for y in ys], [r] * len(ys)


def test_a_wall_of_zones_from_edge_to_edge_blocks_the_frame() -> None:
    centers, radii = column(500.0, [70.0 * k for k in range(10)])
    blocked = Problem.create((100, 300), (900, 300), centers, radii, bounds=FRAME)
    assert blocked_leg(blocked) == 0
    assert SEARCH_ONLY.plan(blocked).status is PlanStatus.FAILED
    assert make_planner("optimal").plan(blocked).status is PlanStatus.INFEASIBLE
    assert make_planner("agp").plan(blocked).status is PlanStatus.INFEASIBLE
    # one zone fewer leaves a gap (70 px between neighbours 140 px apart): not blocked
    gap = Problem.create((100, 300), (900, 300), centers[:4] + centers[5:], radii[1:],
                         bounds=FRAME)  # fmt: skip
    assert blocked_leg(gap) is None
    assert make_planner("optimal").plan(gap).ok


def test_without_bounds_an_edge_to_edge_wall_can_be_walked_around() -> None:
    centers, radii = column(500.0, [70.0 * k for k in range(10)])
    assert not proves_infeasible(Problem.create((100, 300), (900, 300), centers, radii))


def test_a_ring_around_the_goal_blocks_without_touching_an_edge() -> None:
    angles = np.linspace(0.0, 2 * np.pi, 12, endpoint=False)
    ring = np.stack([700 + 120 * np.cos(angles), 300 + 120 * np.sin(angles)], axis=1)
    inside = Problem.create((100, 300), (700, 300), ring, [40.0] * 12, bounds=FRAME)
    assert proves_infeasible(inside)
    outside = Problem.create((100, 300), (100, 500), ring, [40.0] * 12, bounds=FRAME)
    assert not proves_infeasible(outside)  # the segment crosses the ring twice, or never


def test_a_hook_from_one_edge_encloses_only_what_it_cuts_off() -> None:
    # a U hanging from the top edge: down at x = 300, across at y = 400, up at x = 700
    ys = [0, 60, 120, 180, 240, 300, 360, 400]
    pts = [(300, y) for y in ys] + [(x, 400) for x in range(360, 700, 60)]
    pts += [(700, y) for y in reversed(ys)]
    radii = [40.0] * len(pts)
    assert proves_infeasible(Problem.create((500, 200), (500, 550), pts, radii, bounds=FRAME))
    assert not proves_infeasible(Problem.create((100, 200), (900, 200), pts[:8], radii[:8],
                                                bounds=FRAME))  # fmt: skip


def test_the_blocked_leg_of_a_waypoint_tour_is_named() -> None:
    centers, radii = column(500.0, [70.0 * k for k in range(10)])
    p = Problem.create((100, 300), (150, 500), centers, radii, bounds=FRAME, via=[(200, 100)])
    assert blocked_leg(p) is None  # both legs stay left of the wall
    p = Problem.create((100, 300), (150, 500), centers, radii, bounds=FRAME, via=[(800, 100)])
    assert blocked_leg(p) == 0
    p = Problem.create((100, 300), (800, 500), centers, radii, bounds=FRAME, via=[(200, 100)])
    assert blocked_leg(p) == 1


def test_no_answer_for_a_point_inside_a_zone_or_off_the_frame() -> None:
    centers, radii = column(500.0, [70.0 * k for k in range(10)])
    assert blocked_leg(Problem.create((500, 300), (900, 300), centers, radii, bounds=FRAME)) is None
    assert blocked_leg(Problem.create((-5, 300), (900, 300), centers, radii, bounds=FRAME)) is None


def test_zones_that_only_touch_leave_a_passable_gap() -> None:
    centers, radii = column(500.0, [0.0, 80.0, 160.0, 240.0, 320.0, 400.0, 480.0, 560.0])
    touching = Problem.create((100, 300), (900, 300), centers, radii, bounds=FRAME)
    assert not proves_infeasible(touching)


def test_a_pinch_the_validity_check_accepts_is_never_called_closed() -> None:
    # neighbours overlap by 1.5 CLEARANCE_TOL: the straight line through the overlap grazes
    # both zones by 0.75 CLEARANCE_TOL, which every planner's validity check accepts
    overlap = 1.5 * CLEARANCE_TOL
    ys = [0.0, 80.0 - overlap, 160.0 - 2 * overlap, 240.0 - 3 * overlap]
    centers, radii = column(500.0, ys)
    pinch_y = 40.0 - overlap / 2
    p = Problem.create((100, pinch_y), (900, pinch_y), centers, radii, bounds=(1000.0, 270.0))
    assert path_is_valid(np.array([p.start, p.goal]), p)
    assert blocked_leg(p) is None
    # a little more overlap (past 2 SHRINK) and the pinch is a wall
    deeper = 2.5 * SHRINK
    centers, radii = column(500.0, [0.0, 80.0 - deeper, 160.0 - 2 * deeper, 240.0 - 3 * deeper])
    closed = Problem.create((100, 40), (900, 40), centers, radii, bounds=(1000.0, 270.0))
    assert not path_is_valid(np.array([closed.start, closed.goal]), closed)
    assert blocked_leg(closed) == 0


def test_one_zone_across_the_whole_frame_is_a_wall() -> None:
    # a single zone reaching past the top and the bottom edge (cf. a vessel wall cell)
    p = Problem.create((100, 300), (900, 300), [(500.0, 300.0)], [320.0], bounds=FRAME)
    assert blocked_leg(p) == 0
    assert SEARCH_ONLY.plan(p).status is PlanStatus.FAILED
    beside = Problem.create((100, 300), (100, 500), [(500.0, 300.0)], [320.0], bounds=FRAME)
    assert blocked_leg(beside) is None


scenes = st.tuples(
    st.integers(0, 2**32 - 1), st.integers(3, 30), st.floats(15.0, 80.0, allow_nan=False)
)


@settings(max_examples=150, deadline=None)
@given(scenes)
def test_infeasible_exactly_when_the_exact_search_finds_nothing(
    scene: tuple[int, int, float],
) -> None:
    seed, n, r_max = scene
    rng = np.random.default_rng(seed)
    centers = rng.uniform(0.0, 400.0, (n, 2))
    radii = rng.uniform(10.0, r_max, n)
    start, goal = rng.uniform(1.0, 399.0, (2, 2))
    p = Problem.create(start, goal, centers, radii, bounds=(400.0, 400.0))
    plan = SEARCH_ONLY.plan(p)
    if plan.status in (PlanStatus.START_IN_COLLISION, PlanStatus.GOAL_IN_COLLISION):
        assert blocked_leg(p) is None
        return
    assert proves_infeasible(p) == (not plan.ok)
    checked = make_planner("optimal").plan(p)  # the same answer, with the test inside
    assert checked.ok == plan.ok
    assert checked.status is (plan.status if plan.ok else PlanStatus.INFEASIBLE)


@settings(max_examples=100, deadline=None)
@given(st.floats(20.0, 80.0), st.floats(0.0, 4.0), st.integers(1, 3))
def test_a_grazing_path_through_a_wall_is_never_called_infeasible(
    r: float, depth: float, gap: int
) -> None:
    """A wall of zones whose neighbours overlap by 0–4 CLEARANCE_TOL; the straight path runs
    through pinch number ``gap``.  Whenever the test says infeasible, that path must be
    invalid (it grazes both zones by about half the overlap)."""
    overlap = depth * CLEARANCE_TOL
    ys = np.arange(0.0, 400.0 + 2 * r, 2 * r - overlap)
    centers = np.stack([np.full(len(ys), 200.0), ys], axis=1)
    y = float(ys[gap - 1] + r - overlap / 2)
    p = Problem.create((50.0, y), (350.0, y), centers, np.full(len(ys), r), bounds=(400.0, 400.0))
    straight = np.array([p.start, p.goal])
    if proves_infeasible(p):
        assert not path_is_valid(straight, p)
    if depth < 1.9:
        assert not proves_infeasible(p)


def _tour(seed: int, n: int, r_max: float, vias: int, bounded: bool) -> Problem:
    """A random frame: a wavy wall of overlapping zones from edge to edge (a zone missing now
    and then, which leaves a gap), ``n`` zones of clutter, a tour through ``vias`` waypoints
    (points inside zones or off the frame now and then: no answer)."""
    rng = np.random.default_rng(seed)
    r_wall = rng.uniform(20.0, 40.0)
    ys = np.arange(-20.0, 430.0, 1.6 * r_wall)
    xs = 200.0 + np.cumsum(rng.normal(0.0, 0.3 * r_wall, len(ys)))
    wall = np.stack([xs, ys], axis=1)[rng.uniform(size=len(ys)) > 0.04]
    clutter = rng.uniform(-30.0, 430.0, (n, 2))
    centers = np.vstack([wall, clutter])
    radii = np.concatenate([np.full(len(wall), r_wall), rng.uniform(SHRINK / 2, r_max, n)])
    points = rng.uniform(-5.0, 405.0, (vias + 2, 2))
    return Problem.create(
        points[0], points[-1], centers, radii, bounds=(400.0, 400.0) if bounded else None,
        via=points[1:-1],
    )  # fmt: skip


@settings(max_examples=300, deadline=None)
@given(
    st.integers(0, 2**32 - 1),
    st.integers(0, 30),
    st.floats(15.0, 60.0),
    st.integers(0, 3),
    st.booleans(),
)
def test_the_compiled_test_answers_as_the_numpy_reference(
    seed: int, n: int, r_max: float, vias: int, bounded: bool
) -> None:
    """planners.separation_kernel against blocked_leg_reference on random tours."""
    p = _tour(seed, n, r_max, vias, bounded)
    assert blocked_leg(p) == blocked_leg_reference(p)


def test_the_random_tours_cover_every_answer() -> None:
    """The tours above are blocked on some leg, free, or out of the test's scope, each often
    (so the comparison is not between two Nones); both tests agree on these too."""
    answers = {"blocked": 0, "later leg": 0, "none": 0}
    for seed in range(400):
        p = _tour(seed, seed % 12, 20.0 + seed % 40, seed % 4, seed % 3 > 0)
        leg = blocked_leg(p)
        assert leg == blocked_leg_reference(p)
        answers["none" if leg is None else "later leg" if leg > 0 else "blocked"] += 1
    assert answers["blocked"] >= 20 and answers["later leg"] >= 10 and answers["none"] >= 100, (
        answers
    )


@settings(max_examples=100, deadline=None)
@given(st.floats(20.0, 80.0), st.floats(0.0, 4.0), st.integers(1, 3), st.booleans())
def test_the_compiled_test_decides_grazing_walls_as_the_reference(
    r: float, depth: float, gap: int, bounded: bool
) -> None:
    """Walls whose neighbours overlap by 0–4 CLEARANCE_TOL (the overlap test at its
    round-off), crossed at a pinch, at a zone's centre and beyond the wall's end."""
    overlap = depth * CLEARANCE_TOL
    ys = np.arange(0.0, 400.0 + 2 * r, 2 * r - overlap)
    centers = np.stack([np.full(len(ys), 200.0), ys], axis=1)
    for y in (float(ys[gap - 1] + r - overlap / 2), float(ys[gap]), 399.0):
        p = Problem.create(
            (50.0, y), (350.0, 400.0 - y), centers, np.full(len(ys), r),
            bounds=(400.0, 400.0) if bounded else None,
        )  # fmt: skip
        assert blocked_leg(p) == blocked_leg_reference(p)


def test_the_compiled_test_finds_what_the_reference_finds_on_property_scenes() -> None:
    """Both answers on the planners' 2D property scenes (0–80 overlapping circles of 10–160 px
    in 2000² px, a third of them unbounded; seldom blocked: the tours above cover that)."""
    for p in random_problems(300, seed=41):
        assert blocked_leg(p) == blocked_leg_reference(p)
