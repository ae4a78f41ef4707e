"""Navigator state machine: GLOBAL / ESCAPE / HOLD / ARRIVED, targets, local-only, veto."""

from __future__ import annotations

import math
import time
from typing import Any, TypedDict, Unpack

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planners.escape.rule import RuleEscapeController
from planners.escape.types import EscapeCase
from planners.geometry import point_clearance
from planners.navigation.navigator import Navigator, veto_reach
from planners.navigation.replan import ReplanPolicy
from planners.navigation.steering import clamp_radii, steer_point
from planners.navigation.types import Mode, NavConfig, NavObservation
from planners.navigation.veto import forecast_clearance, forecast_clearance_reference, veto
from planners.registry import make_planner
from planners.types import Deadline, Plan, PlanStatus, Problem, failed_plan

PURE = NavConfig(arrival_radius=20.0, safety_filter=False)


class FailingPlanner:
    name = "fail"

    def __init__(self) -> None:
        self.calls = 0

    def plan(self, problem: Problem) -> Plan:
        self.calls += 1
        return failed_plan(self.name, problem, PlanStatus.FAILED, 0.0)


class CountingPlanner:
    name = "agp"

    def __init__(self, planner: str = "agp") -> None:
        self.calls = 0
        self.inner = make_planner(planner)

    def plan(self, problem: Problem) -> Plan:
        self.calls += 1
        return self.inner.plan(problem)


class ObsExtras(TypedDict, total=False):
    """The keyword-only fields of :meth:`NavObservation.create` the tests set."""

    robot_velocity: object
    bounds: object
    body_radii: object
    robot_radius: float


class Obstacles(TypedDict):
    """The obstacle fields of :func:`obs`, passed as keywords."""

    centers: object
    radii: object
    velocities: object


def obs(
    robot: object,
    centers: object = (),
    radii: object = (),
    velocities: object | None = None,
    speed: float = 10.0,
    **kw: Unpack[ObsExtras],
) -> NavObservation:
    return NavObservation.create(robot, speed, centers, radii, velocities, **kw)


def test_global_escape_global_switching() -> None:
    nav = Navigator(make_planner("agp"), RuleEscapeController(hold_frames=1), PURE)
    nav.set_targets([(1000.0, 0.0)])
    far = nav.step(obs((0.0, 0.0), [(500.0, 400.0)], [50.0]))
    assert far.mode is Mode.GLOBAL and far.plan is not None and far.plan.ok
    assert far.heading is not None and abs(far.heading) < 1e-6
    inside = nav.step(obs((0.0, 0.0), [(30.0, 0.0)], [60.0]))
    assert inside.mode is Mode.ESCAPE and inside.case is EscapeCase.CASE_II
    assert ("escape_enter", "local escape controller took over") in inside.events
    assert inside.heading is not None and abs(abs(inside.heading) - math.pi) < 1e-6  # away
    back = nav.step(obs((0.0, 0.0), [(500.0, 400.0)], [50.0]))
    assert back.mode is Mode.GLOBAL
    assert any(kind == "escape_exit" for kind, _ in back.events)


def test_arrow_tip_triggers_case_one() -> None:
    nav = Navigator(make_planner("agp"), RuleEscapeController(hold_frames=1), PURE)
    nav.set_targets([(1000.0, 0.0)])
    nav.step(obs((0.0, 0.0)))  # heading 0 established
    # centre outside the zone, tip m + (v_m + v_c,max)·ĥ = (14, 0) inside it
    d = nav.step(obs((0.0, 0.0), [(60.0, 0.0)], [50.0], velocities=[(-4.0, 0.0)]))
    assert d.mode is Mode.ESCAPE and d.case is EscapeCase.CASE_I
    assert d.steer_point is not None and d.steer_point[0] < 0.0  # a' = 2m − a, behind


def test_sequential_targets_then_arrived() -> None:
    nav = Navigator(None, None, NavConfig(use_global=False, safety_filter=False))
    nav.set_targets([(100.0, 0.0), (100.0, 100.0)])
    d = nav.step(obs((90.0, 0.0)))
    assert d.target_index == 1 and any(k == "target_reached" for k, _ in d.events)
    assert d.heading is not None and abs(d.heading - math.atan2(100.0, 10.0)) < 1e-9
    done = nav.step(obs((100.0, 95.0)))
    assert done.mode is Mode.ARRIVED and done.heading is None and nav.finished
    assert any(k == "targets_complete" for k, _ in done.events)


def test_loop_targets_wraps_around() -> None:
    nav = Navigator(None, None, NavConfig(use_global=False, loop_targets=True))
    nav.set_targets([(0.0, 0.0), (100.0, 0.0)])
    nav.step(obs((0.0, 0.0)))
    d = nav.step(obs((100.0, 0.0)))
    assert d.target_index == 0 and d.mode is Mode.GLOBAL


def test_operator_waypoints_come_first() -> None:
    nav = Navigator(make_planner("agp"), None, PURE)
    nav.set_targets([(400.0, 0.0)])
    nav.set_waypoints([(200.0, 200.0)])
    d = nav.step(obs((0.0, 0.0)))
    assert d.plan is not None and d.plan.ok and d.heading is not None
    assert abs(d.heading - math.pi / 4) < 1e-6
    d = nav.step(obs((195.0, 195.0)))
    assert len(nav.remaining_waypoints) == 0
    assert d.heading is not None and abs(d.heading - math.atan2(-195.0, 205.0)) < 0.05


def test_moving_target_is_followed_without_losing_progress() -> None:
    nav = Navigator(None, None, NavConfig(use_global=False))
    nav.set_targets([(100.0, 0.0)])
    nav.step(obs((0.0, 0.0)))
    nav.move_targets([(0.0, 100.0)])
    d = nav.step(obs((0.0, 0.0)))
    assert d.heading is not None and abs(d.heading - math.pi / 2) < 1e-9
    assert d.target is not None and np.allclose(d.target, (0.0, 100.0))


def test_hold_when_nothing_is_safe_and_event_once() -> None:
    planner = FailingPlanner()
    nav = Navigator(planner, None, PURE)
    nav.set_targets([(500.0, 0.0)])
    first = nav.step(obs((0.0, 0.0)))
    second = nav.step(obs((0.0, 0.0)))
    assert first.mode is Mode.HOLD and first.heading is None and first.holding
    assert sum(k == "hold" for k, _ in first.events) == 1
    assert not any(k == "hold" for k, _ in second.events)
    assert planner.calls == 1  # a failed plan holds for ReplanPolicy.failed_hold frames
    for _ in range(8):
        assert nav.step(obs((0.0, 0.0))).mode is Mode.HOLD
    assert planner.calls == 2  # retried after 5 frames
    nav.set_targets([(0.0, 500.0)])  # a new target is planned at once
    nav.step(obs((0.0, 0.0)))
    assert planner.calls == 3
    every = FailingPlanner()
    nav = Navigator(every, None, NavConfig(safety_filter=False, replan=ReplanPolicy(1)))
    nav.set_targets([(500.0, 0.0)])
    for _ in range(3):
        nav.step(obs((0.0, 0.0)))
    assert every.calls == 3  # the paper's every-frame replanning retries every frame


def test_agp_only_replans_out_of_a_containing_zone() -> None:
    nav = Navigator(make_planner("agp"), None, PURE)
    nav.set_targets([(600.0, 0.0)])
    d = nav.step(obs((0.0, 0.0), [(40.0, 0.0)], [80.0]))
    assert d.mode is Mode.GLOBAL and d.plan is not None and d.plan.ok
    assert d.heading is not None and abs(d.heading) > 0.3  # around, not through


def test_local_only_uses_straight_line_and_escape() -> None:
    cfg = NavConfig(use_global=False, safety_filter=False)
    nav = Navigator(make_planner("agp"), RuleEscapeController(hold_frames=1), cfg)
    nav.set_targets([(0.0, 500.0)])
    d = nav.step(obs((0.0, 0.0), [(300.0, 250.0)], [50.0]))
    assert d.mode is Mode.GLOBAL and d.plan is None
    assert d.heading is not None and abs(d.heading - math.pi / 2) < 1e-12
    e = nav.step(obs((0.0, 0.0), [(0.0, -30.0)], [50.0]))
    assert e.mode is Mode.ESCAPE and e.heading is not None
    assert abs(e.heading - math.pi / 2) < 1e-9  # straight away from the obstacle


def test_plan_is_reused_only_while_valid() -> None:
    agp = CountingPlanner()
    nav = Navigator(agp, None, NavConfig(safety_filter=False))
    nav.set_targets([(1000.0, 0.0)])
    for x in (0.0, 10.0, 20.0):
        nav.step(obs((x, 0.0)))
    assert agp.calls == 1
    nav.step(obs((30.0, 0.0), [(150.0, 0.0)], [40.0]))  # an obstacle crosses the horizon
    assert agp.calls == 2
    every = CountingPlanner()
    nav = Navigator(every, None, NavConfig(safety_filter=False, replan=ReplanPolicy(1)))
    nav.set_targets([(1000.0, 0.0)])
    for x in (0.0, 10.0, 20.0):
        nav.step(obs((x, 0.0)))
    assert every.calls == 3


def test_veto_turns_away_from_a_forecast_collision() -> None:
    kw: Obstacles = {"centers": [(40.0, 0.0)], "radii": [70.0], "velocities": [(-5.0, 0.0)]}
    nav = Navigator(None, None, NavConfig(use_global=False))
    nav.set_targets([(500.0, 0.0)])
    d = nav.step(obs((0.0, 0.0), body_radii=[30.0], **kw))
    assert d.vetoed and d.heading is not None and abs(d.heading) > math.pi / 2
    raw = Navigator(None, None, NavConfig(use_global=False, safety_filter=False))
    raw.set_targets([(500.0, 0.0)])
    assert raw.step(obs((0.0, 0.0), body_radii=[30.0], **kw)).heading == 0.0


def test_idle_without_targets() -> None:
    d = Navigator(make_planner("agp")).step(obs((0.0, 0.0)))
    assert d.mode is Mode.IDLE and d.heading is None


def test_steer_point_is_first_beyond_gamma() -> None:
    w = np.array([[0.0, 0.0], [10.0, 0.0], [20.0, 0.0], [30.0, 0.0]])
    assert np.allclose(steer_point(w, np.zeros(2), 15.0), (20.0, 0.0))
    assert np.allclose(steer_point(w, np.zeros(2), 50.0), (30.0, 0.0))


coord = st.floats(-500.0, 500.0, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(
    pts=st.lists(st.tuples(coord, coord), min_size=1, max_size=4),
    zones=st.lists(st.tuples(coord, coord, st.floats(1.0, 300.0)), min_size=1, max_size=8),
)
def test_clamped_zones_never_contain_the_points(
    pts: list[tuple[float, float]], zones: list[tuple[float, float, float]]
) -> None:
    p = np.array(pts, dtype=np.float64)
    c = np.array([z[:2] for z in zones], dtype=np.float64)
    r = np.array([z[2] for z in zones], dtype=np.float64)
    clamped = clamp_radii(p, c, r, 1e-3)
    assert np.all(clamped <= r) and np.all(clamped >= 0.0)
    assert point_clearance(p, c, clamped).min() >= -1e-9


def test_image_border_is_a_zone_for_the_escape_controller() -> None:
    cfg = NavConfig(use_global=False, safety_filter=False)
    nav = Navigator(None, RuleEscapeController(hold_frames=1), cfg)
    nav.set_targets([(0.0, 50.0)])
    kw: ObsExtras = {"bounds": (500.0, 500.0), "robot_radius": 10.0, "body_radii": [30.0]}
    d = nav.step(obs((20.0, 250.0), [(400.0, 100.0)], [48.0], **kw))
    assert d.mode is Mode.ESCAPE and d.case is EscapeCase.CASE_II
    assert d.heading is not None and abs(d.heading) < 1e-9  # straight off the wall
    no_walls = Navigator(
        None,
        RuleEscapeController(hold_frames=1),
        NavConfig(use_global=False, safety_filter=False, wall_zones=False),
    )
    no_walls.set_targets([(0.0, 50.0)])
    assert no_walls.step(obs((20.0, 250.0), [(400.0, 100.0)], [48.0], **kw)).mode is Mode.GLOBAL


def test_veto_sees_the_border_and_dodges_a_faster_chaser() -> None:
    nav = Navigator(None, None, NavConfig(use_global=False))
    nav.set_targets([(250.0, 0.0)])
    # a chaser at 14 px/frame from below, robot fleeing upward at 10 px/frame into the border
    kw: ObsExtras = {"bounds": (500.0, 500.0), "robot_radius": 10.0, "body_radii": [40.0]}
    d = nav.step(obs((250.0, 60.0), [(250.0, 130.0)], [58.0], [(0.0, -14.0)], **kw))
    assert d.vetoed and d.heading is not None
    assert abs(math.cos(d.heading)) > 0.7  # sideways, not up into the border


def test_veto_ignores_static_obstacles_beyond_the_next_frame() -> None:
    nav = Navigator(None, None, NavConfig(use_global=False))
    nav.set_targets([(500.0, 0.0)])
    # a static obstacle 40 px ahead: reachable in 4 frames, not in the next one
    d = nav.step(obs((0.0, 0.0), [(80.0, 0.0)], [50.0], body_radii=[40.0]))
    assert not d.vetoed and d.heading == 0.0
    moving = nav.step(obs((0.0, 0.0), [(80.0, 0.0)], [50.0], [(-1.0, 0.0)], body_radii=[40.0]))
    assert moving.vetoed


def test_plans_keep_the_slack_and_survive_a_zone_creeping_closer() -> None:
    # a zone moving 6 px/frame across the line: the (tangent) optimal plan clears it by
    # min(ReplanPolicy.slack, fastest obstacle speed), so the next frame, with the zone 4 px
    # closer, keeps the plan; without slack it plans tangent to them, and a static zone is
    # cleared by the steering chord's cut, √(r² + γ²) − r (chord_slack)
    vel = [(0.0, -6.0)]
    for slack, calls in ((8.0, 1), (0.0, 2)):
        planner = CountingPlanner("optimal")
        cfg = NavConfig(safety_filter=False, replan=ReplanPolicy(slack=slack))
        nav = Navigator(planner, None, cfg)
        nav.set_targets([(1000.0, 0.0)])
        first = nav.step(obs((0.0, 0.0), [(300.0, 20.0)], [80.0], vel))
        assert first.plan is not None and first.plan.ok
        zone = (np.array([[300.0, 20.0]]), np.array([80.0]))
        clear = point_clearance(first.plan.waypoints, *zone).min()
        assert min(slack, 6.0) - 0.05 <= clear <= min(slack, 6.0) + 0.05
        nav.step(obs((10.0, 0.0), [(300.0, 16.0)], [80.0], vel))
        assert planner.calls == calls
    still = Navigator(make_planner("optimal"), None, NavConfig(safety_filter=False))
    still.set_targets([(1000.0, 0.0)])
    plan = still.step(obs((0.0, 0.0), [(300.0, 20.0)], [80.0])).plan
    assert plan is not None
    cut = math.sqrt(80.0**2 + 20.0**2) - 80.0  # γ = 20 px, NavConfig's default
    assert abs(point_clearance(plan.waypoints, *zone).min() - cut) < 0.05


WALL = [(500.0, 70.0 * k) for k in range(10)]  # edge to edge across a 1000 × 600 frame


def test_a_blocked_frame_holds_as_infeasible_without_calling_the_planner() -> None:
    planner = CountingPlanner()
    nav = Navigator(planner, None, NavConfig(safety_filter=False))
    nav.set_targets([(900.0, 300.0)])
    d = nav.step(obs((100.0, 300.0), WALL, [40.0] * 10, bounds=(1000.0, 600.0)))
    assert d.mode is Mode.HOLD and d.plan is not None
    assert d.plan.status is PlanStatus.INFEASIBLE and planner.calls == 0
    assert ("hold", "nothing is safe (infeasible); field off") in d.events
    searching = Navigator(planner, None, NavConfig(safety_filter=False, infeasibility_test=False))
    searching.set_targets([(900.0, 300.0)])
    d = searching.step(obs((100.0, 300.0), WALL, [40.0] * 10, bounds=(1000.0, 600.0)))
    # without the navigator's test, AGP proves it itself (before its exact repairs)
    assert d.plan is not None and d.plan.status is PlanStatus.INFEASIBLE and planner.calls == 1


class SlowPlanner(CountingPlanner):
    """AGP that burns ``cpu_ms`` of thread CPU time first (a crowded frame)."""

    def __init__(self, cpu_ms: float) -> None:
        super().__init__()
        self.cpu_ms = cpu_ms

    def plan(self, problem: Problem) -> Plan:
        end = time.thread_time() + self.cpu_ms * 1e-3
        while time.thread_time() < end:
            pass
        return super().plan(problem)


def test_a_plan_after_the_frame_budget_holds_one_frame_then_is_used() -> None:
    planner = SlowPlanner(cpu_ms=5.0)
    nav = Navigator(planner, None, NavConfig(safety_filter=False, frame_budget_ms=1.0))
    nav.set_targets([(1000.0, 0.0)])
    late = nav.step(obs((0.0, 0.0)))
    assert late.mode is Mode.HOLD and late.over_budget and late.plan is not None
    assert late.plan.ok and any(kind == "over_budget" for kind, _ in late.events)
    assert any("frame budget" in msg for kind, msg in late.events if kind == "hold")
    kept = nav.step(obs((0.0, 0.0)))  # the late plan is kept: no new planning this frame
    assert kept.mode is Mode.GLOBAL and not kept.over_budget and planner.calls == 1
    unbounded = Navigator(SlowPlanner(cpu_ms=5.0), None, NavConfig(safety_filter=False))
    unbounded.set_targets([(1000.0, 0.0)])
    assert unbounded.step(obs((0.0, 0.0))).mode is Mode.GLOBAL


class TimingOutPlanner(CountingPlanner):
    """A budgeted planner that always runs out of time."""

    def __init__(self) -> None:
        super().__init__()
        self.deadlines: list[Deadline] = []

    def plan_until(self, problem: Problem, deadline: Deadline) -> Plan:
        self.deadlines.append(deadline)
        return failed_plan(self.name, problem, PlanStatus.TIMEOUT, 0.0)


def test_a_budgeted_planner_gets_the_deadline_and_a_timeout_is_retried() -> None:
    planner = TimingOutPlanner()
    nav = Navigator(planner, None, NavConfig(safety_filter=False, frame_budget_ms=8.0))
    nav.set_targets([(1000.0, 0.0)])
    for _ in range(2):
        d = nav.step(obs((0.0, 0.0)))
        assert d.mode is Mode.HOLD and d.plan is not None
        assert d.plan.status is PlanStatus.TIMEOUT
    assert len(planner.deadlines) == 2 and planner.calls == 0  # plan_until, never plan


class TimingOutAfterFirstPlanner(CountingPlanner):
    """A budgeted AGP that plans once, then always runs out of time; it records how much
    CPU time each deadline left it when it was called [ms]."""

    def __init__(self) -> None:
        super().__init__()
        self.left_ms: list[float] = []

    def plan_until(self, problem: Problem, deadline: Deadline) -> Plan:
        self.left_ms.append(deadline.remaining_ms())
        if len(self.left_ms) == 1:
            return self.inner.plan(problem)
        return failed_plan(self.name, problem, PlanStatus.TIMEOUT, 0.0)


def test_a_routine_replan_out_of_time_keeps_the_valid_plan_and_retries_later() -> None:
    planner = TimingOutAfterFirstPlanner()
    policy = ReplanPolicy(replan_every=2, warm_ms=2.0, warm_retry=1)
    config = NavConfig(safety_filter=False, frame_budget_ms=50.0, replan=policy)
    nav = Navigator(planner, None, config)
    nav.set_targets([(1000.0, 0.0)])
    first = nav.step(obs((0.0, 0.0)))
    assert first.mode is Mode.GLOBAL and first.plan is not None and first.plan.ok
    assert planner.left_ms[0] > 2.0  # a fresh plan without a valid one gets the frame's budget
    kept = nav.step(obs((10.0, 0.0)))  # reused: no call
    assert len(planner.left_ms) == 1 and kept.mode is Mode.GLOBAL
    due = nav.step(obs((20.0, 0.0)))  # the replan is due, the kept plan still valid
    assert len(planner.left_ms) == 2 and planner.left_ms[1] <= 2.0  # the warm budget only
    assert due.mode is Mode.GLOBAL and due.plan is not None and due.plan.ok
    assert due.plan.info.get("warm") == "kept" and not due.over_budget
    np.testing.assert_array_equal(due.plan.waypoints[0], (20.0, 0.0))
    nav.step(obs((30.0, 0.0)))  # warm_retry = 1: one more frame on the kept plan
    assert len(planner.left_ms) == 2
    nav.step(obs((40.0, 0.0)))
    assert len(planner.left_ms) == 3


def test_a_replan_out_of_time_without_a_valid_plan_holds() -> None:
    planner = TimingOutAfterFirstPlanner()
    policy = ReplanPolicy(replan_every=2, warm_ms=2.0)
    nav = Navigator(
        planner, None, NavConfig(safety_filter=False, frame_budget_ms=50.0, replan=policy)
    )
    nav.set_targets([(1000.0, 0.0)])
    assert nav.step(obs((0.0, 0.0))).mode is Mode.GLOBAL
    # a zone now sits on the kept plan's horizon: no fallback, the full budget, then HOLD
    d = nav.step(obs((10.0, 0.0), [(150.0, 0.0)], [40.0]))
    assert len(planner.left_ms) == 2 and planner.left_ms[1] > 2.0
    assert d.mode is Mode.HOLD and d.plan is not None and d.plan.status is PlanStatus.TIMEOUT


def test_without_a_frame_budget_no_replan_is_cut_short() -> None:
    planner = TimingOutAfterFirstPlanner()
    nav = Navigator(planner, None, NavConfig(safety_filter=False, replan=ReplanPolicy(2)))
    nav.set_targets([(1000.0, 0.0)])
    for x in (0.0, 10.0, 20.0):
        assert nav.step(obs((x, 0.0))).mode is Mode.GLOBAL
    assert planner.left_ms == [] and planner.calls == 2  # plan(), never plan_until


def crowded_frame(rng: np.random.Generator) -> tuple[NavObservation, float | None]:
    """A frame of 0–40 obstacles round a robot that may sit by the border: a third static,
    most within a few body radii (clearances from −5 to 150 px), some closing in fast."""
    n = int(rng.integers(0, 41))
    w, h = 1000.0, 800.0
    robot = rng.uniform([5.0, 5.0], [w - 5.0, h - 5.0])
    body = rng.uniform(10.0, 60.0, n)
    theta = rng.uniform(0.0, 2.0 * np.pi, n)
    unit = np.stack([np.cos(theta), np.sin(theta)], axis=1)
    centers = robot + (body + rng.uniform(-5.0, 150.0, n))[:, None] * unit
    speed = rng.uniform(0.0, 8.0, n) * (rng.random(n) < 0.66)
    velocities = -speed[:, None] * unit + rng.normal(0.0, 1.0, (n, 2)) * (speed[:, None] > 0)
    frame = obs(
        robot,
        centers,
        body + 20.0,
        velocities,
        speed=float(rng.uniform(2.0, 12.0)),
        bounds=(w, h),
        body_radii=body,
        robot_radius=float(rng.uniform(0.0, 30.0)),
    )
    heading = None if rng.random() < 0.1 else float(rng.uniform(-math.pi, math.pi))
    return frame, heading


def veto_with(o: NavObservation, heading: float | None, keep: np.ndarray) -> object:
    return veto(
        o.robot,
        heading,
        o.robot_speed,
        o.centers[keep],
        o.velocities[keep],
        o.contact_radii[keep],
        box=o.box(),
    )


def test_the_veto_decides_the_same_with_only_the_obstacles_in_reach() -> None:
    rng = np.random.default_rng(14)
    closer = 0  # frames where a smaller reach (the comfort cap, 20 px) would change the answer
    for _ in range(600):
        o, heading = crowded_frame(rng)
        near = veto_reach(o, 10)
        every = veto_with(o, heading, np.ones(len(o.radii), dtype=bool))
        assert veto_with(o, heading, near) == every
        gap = np.linalg.norm(o.centers - o.robot, axis=1) - o.contact_radii
        closer += veto_with(o, heading, gap < 10.0) != every
    assert closer >= 20  # the frames are ones where dropping an obstacle too many shows


def test_the_veto_reach_drops_far_obstacles_and_keeps_a_fast_one() -> None:
    o = obs(
        (500.0, 400.0),
        [(900.0, 400.0), (700.0, 400.0), (540.0, 400.0)],
        [30.0, 30.0, 30.0],
        [(0.0, 0.0), (-20.0, 0.0), (0.0, 0.0)],
        bounds=(1000.0, 800.0),
        body_radii=[10.0, 10.0, 10.0],
    )
    # far and static: out; 200 px away but closing at 20 px/frame: in; 40 px away: in
    assert veto_reach(o, 10).tolist() == [False, True, True]


def veto_all_candidates(o: NavObservation, heading: float | None) -> tuple[float | None, bool]:
    """The veto as it was before its safe-proposal shortcut: every candidate forecast at once
    (the proposal first), the proposal kept when its clearance ≥ the 2 px margin."""
    if len(o.radii) == 0:
        return heading, False
    angles = np.arange(32) * (2.0 * math.pi / 32)
    cand = [np.zeros(2)] + [o.robot_speed * np.array([math.cos(a), math.sin(a)]) for a in angles]
    headings: list[float | None] = [None, *angles.tolist()]
    if heading is not None:
        cand.insert(0, o.robot_speed * np.array([math.cos(heading), math.sin(heading)]))
        headings.insert(0, heading)
    clear = forecast_clearance(
        o.robot, np.array(cand), o.centers, o.velocities, o.contact_radii, 10, o.box()
    )
    if clear[0] >= 2.0:
        return heading, False
    ref = heading if heading is not None else 0.0
    off = np.array(
        [
            math.pi + 1.0 if h is None else abs((h - ref + math.pi) % (2 * math.pi) - math.pi)
            for h in headings
        ]
    )
    score = np.minimum(clear, 20.0) - 2.0 * off
    return headings[int(np.argmax(score))], True


def test_the_veto_forecasting_a_safe_proposal_alone_decides_as_with_every_candidate() -> None:
    rng = np.random.default_rng(15)
    vetoed = 0
    for _ in range(600):
        o, heading = crowded_frame(rng)
        answer = veto_with(o, heading, np.ones(len(o.radii), dtype=bool))
        assert answer == veto_all_candidates(o, heading)
        vetoed += answer[1]
    assert 60 <= vetoed <= 540  # both branches, many times


def test_the_plan_cache_tests_a_kept_plans_horizon_at_most_once_per_frame(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """lookup gives reuse's answer and the warm start's fallback from one horizon test."""
    from planners.navigation import replan

    tests: list[int] = []
    real = replan._horizon_clear

    def counted(*args: Any) -> bool:
        tests.append(1)
        return real(*args)

    monkeypatch.setattr(replan, "_horizon_clear", counted)
    w = np.stack([np.linspace(0.0, 500.0, 51), np.zeros(51)], axis=1)
    plan = Plan("agp", PlanStatus.EXACT, w[[0, -1]], w, 500.0, 0.0)
    goal, robot = np.array([500.0, 0.0]), np.array([0.0, 0.0])
    clear, none = np.array([[250.0, 200.0]]), np.array([40.0])
    blocked = np.array([[250.0, 10.0]])
    cache = replan.PlanCache(ReplanPolicy(replan_every=3))

    def look(centers: np.ndarray, incumbent: bool) -> tuple[Plan | None, Plan | None]:
        tests.clear()
        return cache.lookup(robot, goal, 0, centers, none, incumbent=incumbent)

    cache.store(plan, goal, 0)
    kept, fallback = look(clear, True)  # age 0 → 1: kept, no fallback needed
    assert kept is not None and fallback is None and len(tests) == 1
    kept, fallback = look(blocked, True)  # the horizon is blocked: replan, nothing to fall on
    assert kept is None and fallback is None and len(tests) == 1
    kept, fallback = look(clear, True)  # age 1 → 2
    assert kept is not None and len(tests) == 1
    kept, fallback = look(clear, True)  # due by age: the still valid plan is the fallback
    assert kept is None and fallback is not None and len(tests) == 1
    assert np.array_equal(fallback.waypoints[0], robot)
    kept, fallback = look(clear, False)  # due, no warm start: no horizon test at all
    assert kept is None and fallback is None and tests == []
    cache.store(plan, goal + 50.0, 0)  # another goal: nothing to keep, nothing tested
    assert look(clear, True) == (None, None) and tests == []


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 40), st.integers(1, 12), st.booleans())
def test_the_compiled_forecast_is_the_numpy_one_on_any_frame(
    seed: int, k: int, horizon: int, boxed: bool
) -> None:
    rng = np.random.default_rng(seed)
    o, _ = crowded_frame(rng)
    steps = rng.normal(0.0, 10.0, (k, 2)) * (rng.random((k, 1)) > 0.1)  # some stay put
    box = o.box() if boxed else None
    args = (o.robot, steps, o.centers, o.velocities, o.contact_radii, horizon, box)
    if len(o.radii):
        np.testing.assert_array_equal(
            forecast_clearance(*args), forecast_clearance_reference(*args)
        )


def test_the_compiled_forecast_is_the_numpy_one_to_the_bit() -> None:
    rng = np.random.default_rng(16)
    for k in range(600):
        o, _ = crowded_frame(rng)
        if len(o.radii) == 0:
            continue
        steps = rng.normal(0.0, 8.0, (1 if k % 3 == 0 else 35, 2))
        box = None if k % 5 == 0 else o.box()
        args = (o.robot, steps, o.centers, o.velocities, o.contact_radii, 10, box)
        np.testing.assert_array_equal(
            forecast_clearance(*args), forecast_clearance_reference(*args)
        )
