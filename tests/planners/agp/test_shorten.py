"""The short mode's passes (planners.agp.shorten) and the mode itself (planners.agp.agp2d):
taut paths stay valid and never get longer, the grid search's paths are valid, and the short
mode is never longer than Algorithm 3 as written where that needs no repair."""

from __future__ import annotations

import math
from functools import cache
from pathlib import Path
from types import ModuleType

import numpy as np
from hypothesis import HealthCheck, given, settings

from planners.agp.agp2d import (
    RELAX_STEPS,
    RELAX_SWEEPS,
    AGPPlanner,
    Mode,
    compiled_shorten,
    plan_agp,
)
from planners.exact.optimal import plan_optimal
from planners.geometry import (
    insert_waypoints,
    path_is_valid,
    point_clearance,
    polyline_length,
    stays_in_bounds,
)
from planners.registry import make_planner
from planners.types import FloatArray, PlanStatus, Problem
from tests.planners.reference_plans import cases, load_rows
from tests.planners.scenes import paper_arenas
from tests.planners.strategies import problems

FAST = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def sh() -> ModuleType:
    return compiled_shorten()


def circles(problem: Problem) -> tuple[FloatArray, float]:
    c = np.ascontiguousarray(problem.centers, dtype=np.float64).reshape(-1, 2)
    r = np.ascontiguousarray(problem.radii, dtype=np.float64)
    return sh().sorted_circles(c, r), float(r.max(initial=0.0))


def assert_valid_polyline(nodes: FloatArray, problem: Problem) -> None:
    dense = insert_waypoints(nodes, 10.0)
    assert path_is_valid(dense, problem) and stays_in_bounds(dense, problem)
    np.testing.assert_array_equal(nodes[0], problem.start)
    np.testing.assert_array_equal(nodes[-1], problem.goal)


def test_sorted_circles_are_sorted_by_x_with_the_shrunk_squares() -> None:
    c = np.array([[30.0, 1.0], [10.0, 2.0], [20.0, 3.0], [10.0, 4.0]])
    r = np.array([5.0, 6.0, 7.0, 1e-9])
    out = sh().sorted_circles(c, r)
    np.testing.assert_array_equal(out[0], [10.0, 10.0, 20.0, 30.0])
    np.testing.assert_array_equal(out[1], [2.0, 4.0, 3.0, 1.0])  # stable on the tie
    np.testing.assert_allclose(out[2], [(6 - 1e-6) ** 2, 0.0, (7 - 1e-6) ** 2, (5 - 1e-6) ** 2])
    np.testing.assert_array_equal(out[3], [6.0, 1e-9, 7.0, 5.0])


@FAST
@given(problems())
def test_taut_passes_keep_a_valid_path_and_never_lengthen_it(problem: Problem) -> None:
    plan = plan_agp(problem, mode=Mode.FAITHFUL)
    if plan.status is not PlanStatus.EXACT:  # only a construction's nodes are valid as given
        return
    circ, rmax = circles(problem)
    nodes = np.ascontiguousarray(plan.nodes)
    taut = sh().shortcut(nodes, circ, rmax, 10.0, 2)
    assert_valid_polyline(taut, problem)
    assert polyline_length(taut) <= polyline_length(nodes) + 1e-9
    relaxed = sh().relax(taut, circ, rmax, RELAX_SWEEPS, RELAX_STEPS)
    assert_valid_polyline(relaxed, problem)
    assert polyline_length(relaxed) <= polyline_length(taut) + 1e-9
    assert sh().path_free(relaxed, circ, rmax)


def test_relax_pulls_a_corner_onto_both_tangents() -> None:
    # one circle between S and E: the shortest one-corner path has both legs tangent, its
    # corner at height h = 500·100 / √(500² − 100²) above the centre
    problem = Problem.create((0.0, 0.0), (1000.0, 0.0), [(500.0, 0.0)], [100.0])
    circ, rmax = circles(problem)
    loose = np.array([[0.0, 0.0], [650.0, 400.0], [1000.0, 0.0]])
    relaxed = sh().relax(loose, circ, rmax, 6, 20)
    h = 500.0 * 100.0 / math.sqrt(500.0**2 - 100.0**2)
    best = 2.0 * math.hypot(500.0, h)
    assert len(relaxed) == 3
    assert best - 1e-6 <= polyline_length(relaxed) <= best + 0.5
    assert point_clearance(relaxed, problem.centers, problem.radii).min() >= -1e-6
    assert sh().path_free(relaxed, circ, rmax)


def test_shortcut_drops_nodes_that_see_each_other() -> None:
    problem = Problem.create((0.0, 0.0), (1000.0, 0.0), [(500.0, 300.0)], [50.0])
    circ, rmax = circles(problem)
    zigzag = np.array([[0.0, 0.0], [250.0, -100.0], [500.0, 100.0], [750.0, -100.0]])
    zigzag = np.vstack([zigzag, [[1000.0, 0.0]]])
    out = sh().shortcut(zigzag, circ, rmax, 10.0, 2)
    assert polyline_length(out) < 1000.0 + 1.0  # nearly the straight line
    assert_valid_polyline(out, problem)


def wall(gap: float | None) -> Problem:
    """A wall of overlapping circles (r = 30 px, every 40 px) across x = 1000 of a 2000²
    frame, with a free gap of at least ``gap`` [px] around y = 1000 (None: closed)."""
    ys = np.arange(0.0, 2001.0, 40.0)
    if gap is not None:
        ys = np.concatenate([ys[ys <= 1000.0 - 30.0 - gap / 2], ys[ys >= 1000.0 + 30.0 + gap / 2]])
    centers = [(1000.0, y) for y in ys]
    return Problem.create(
        (300.0, 300.0), (1700.0, 1700.0), centers, [30.0] * len(centers), bounds=(2000, 2000)
    )


def grid(problem: Problem, cells: int = 80, flood_every: int = 2) -> FloatArray:
    circ, rmax = circles(problem)
    s, e = problem.start, problem.goal
    cell = 2000.0 / cells
    return sh().grid_path(
        circ, rmax, s[0], s[1], e[0], e[1], 2000.0, 2000.0, cell, 2.0, flood_every
    )


def pocket(gap: float | None, ring: float, around_goal: bool) -> Problem:
    """A ring of 30 px zones (radius ``ring``) round the goal or the start, open by ``gap`` px
    (None: closed), among a few free-standing zones."""
    centre = np.array([1500.0, 1500.0]) if around_goal else np.array([500.0, 500.0])
    step = 2.0 * 30.0 - 4.0 if gap is None else 2.0 * 30.0 + gap
    k = int(2.0 * math.pi * ring / step)
    a = 2.0 * math.pi * np.arange(k) / k + 0.3
    ring_c = centre + ring * np.stack([np.cos(a), np.sin(a)], axis=1)
    others = [(1000.0, 700.0), (700.0, 1200.0), (1300.0, 900.0)]
    centers = np.vstack([ring_c, others])
    return Problem.create(
        (500.0, 500.0), (1500.0, 1500.0), centers, [30.0] * len(centers), bounds=(2000, 2000)
    )


def test_grid_threads_a_gap_and_stops_at_a_closed_wall() -> None:
    open_wall = wall(gap=80.0)
    found = grid(open_wall)
    assert len(found) > 2
    assert_valid_polyline(found, open_wall)
    crossing = found[np.argmin(np.abs(found[:, 0] - 1000.0))]
    assert abs(crossing[1] - 1000.0) < 40.0 + 25.0  # through the gap
    assert len(grid(wall(gap=None))) == 0  # closed: the circles overlap everywhere
    assert plan_agp(wall(gap=None)).status is PlanStatus.INFEASIBLE


def test_the_search_from_e_changes_no_answer_round_pockets() -> None:
    """grid_path with its search from E's side (every 1 or 2 A* expansions) gives A*'s
    answer alone, to the bit: rings round E or S, open by a few px to a cell and more, or
    closed, at three grid sizes."""
    found = failed = 0
    for gap in (None, 2.0, 10.0, 30.0, 60.0):
        for ring in (90.0, 160.0, 300.0):
            for around_goal in (True, False):
                problem = pocket(gap, ring, around_goal)
                for cells in (64, 128, 200):
                    alone = grid(problem, cells, flood_every=0)
                    for k in (1, 2):
                        np.testing.assert_array_equal(grid(problem, cells, k), alone)
                    found += len(alone) > 0
                    failed += len(alone) == 0
    assert found >= 20 and failed >= 20


@FAST
@given(problems())
def test_the_search_from_e_changes_no_answer_on_property_scenes(problem: Problem) -> None:
    for cells in (40, 100):
        alone = grid(problem, cells, flood_every=0)
        for k in (1, 2, 5):
            np.testing.assert_array_equal(grid(problem, cells, k), alone)


@FAST
@given(problems())
def test_grid_paths_are_valid(problem: Problem) -> None:
    found = grid(problem, cells=60)
    if len(found):
        assert_valid_polyline(found, problem)


@cache
def stored_scenes() -> list[Problem]:
    rows = load_rows(Path(__file__).parent / "reference_plans.json")
    return [problem for _, problem in cases(rows)]


@FAST
@given(problems())
def test_short_mode_never_longer_where_algorithm_3_needs_no_repair(problem: Problem) -> None:
    # the forward construction is Algorithm 3's own, and the taut passes never lengthen it
    faithful = plan_agp(problem, mode=Mode.FAITHFUL)
    if faithful.status is PlanStatus.EXACT:
        short = plan_agp(problem)
        assert short.status is PlanStatus.EXACT
        assert short.length <= faithful.length * (1 + 1e-9)


def test_short_mode_on_the_stored_scenes() -> None:
    # the stored scenes of every generated family and the property scenes
    compared = 0
    for problem in stored_scenes():
        faithful = plan_agp(problem, mode=Mode.FAITHFUL)
        short = plan_agp(problem)
        if faithful.ok:
            assert short.ok and path_is_valid(short.waypoints, problem)
        if faithful.status is PlanStatus.EXACT:
            compared += 1
            assert short.length <= faithful.length * (1 + 1e-9)
    assert compared > 100


def test_short_mode_on_the_six_paper_arenas() -> None:
    # Fig. 3's arenas: the taut paths are within 4 % of the optimum and shorter than
    # Algorithm 3's in every arena (figures in docs/benchmarks.md)
    for problem in paper_arenas().values():
        short, faithful = plan_agp(problem), plan_agp(problem, mode=Mode.FAITHFUL)
        assert short.status is PlanStatus.EXACT and path_is_valid(short.waypoints, problem)
        assert short.length < faithful.length
        assert short.length <= 1.04 * plan_optimal(problem).length
        assert short.info["direction"] in ("forward", "reverse")


def test_modes_in_the_registry() -> None:
    faithful, short = make_planner("agp-faithful"), make_planner("agp")
    assert isinstance(faithful, AGPPlanner) and faithful.mode is Mode.FAITHFUL
    assert isinstance(short, AGPPlanner) and short.mode is Mode.SHORT
    assert (faithful.name, short.name) == ("agp-faithful", "agp")
    problem = wall(gap=80.0)
    assert faithful.plan(problem).planner == "agp-faithful"
    assert short.plan(problem).planner == "agp"
