"""The table of static bitangents (planners.exact.static_tangents, issue 15 item 5): the masked
candidate kernel against its reference, the graph it gives against the graph built from
scratch, and plans over sequences of problems (walls that stay, cells that move) against the
planner without a table."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.sparse.csgraph import dijkstra

from planners.exact.optimal import arc_steps, plan_optimal
from planners.exact.static_tangents import StaticTangents
from planners.exact.visibility import (
    TangentGraph,
    _candidates,
    _candidates_reference,
    build_graph,
)
from planners.geometry import path_is_valid
from planners.jit import AVAILABLE
from planners.types import FloatArray, PlanStatus, Problem

SETTINGS = settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
seeds = st.integers(0, 2**32 - 1)
W, H = 1200.0, 800.0
BOUNDS = np.array([W, H])


def walls(rng: np.random.Generator) -> tuple[FloatArray, FloatArray]:
    """Two rows of overlapping wall cells along the top and bottom of the box, a column of
    cells across the middle with one gap, and a few static blobs, some overlapping (the
    static zones of a vessel)."""
    x = np.arange(0.0, W + 1.0, 35.0)
    top = np.stack([x, 120.0 + rng.normal(0.0, 12.0, len(x))], axis=1)
    bottom = np.stack([x, 680.0 + rng.normal(0.0, 12.0, len(x))], axis=1)
    y = np.arange(200.0, 601.0, 40.0)
    y = np.delete(y, int(rng.integers(len(y))))  # a gap in the column
    column = np.stack([np.full(len(y), 600.0), y], axis=1)
    blobs = rng.uniform([150.0, 220.0], [1050.0, 580.0], (int(rng.integers(3, 12)), 2))
    c = np.vstack([top, bottom, column, blobs])
    r = np.concatenate(
        [
            rng.uniform(22.0, 30.0, 2 * len(x)),
            np.full(len(y), 25.0),
            rng.uniform(10.0, 60.0, len(blobs)),
        ]
    )
    return c, r


def cells(rng: np.random.Generator, k: int) -> tuple[FloatArray, FloatArray]:
    """``k`` moving cells between the walls."""
    return rng.uniform([80.0, 180.0], [1120.0, 620.0], (k, 2)), rng.uniform(8.0, 25.0, k)


def free_point(
    rng: np.random.Generator, c: FloatArray, r: FloatArray, x: tuple[float, float]
) -> FloatArray:
    """A point between the walls with x in ``x``, outside every zone (by 1 px)."""
    while True:
        p = rng.uniform([x[0], 200.0], [x[1], 600.0])
        if np.all(np.linalg.norm(c - p, axis=1) > r + 1.0):
            return p


def frames(seed: int, count: int) -> list[Problem]:
    """``count`` problems of one vessel: the walls stay, the cells drift a few px a frame (one
    may leave), S and E change."""
    rng = np.random.default_rng(seed)
    wc, wr = walls(rng)
    mc, mr = cells(rng, int(rng.integers(2, 15)))
    out = []
    for _ in range(count):
        mc = mc + rng.normal(0.0, 4.0, mc.shape)
        c, r = np.vstack([wc, mc]), np.concatenate([wr, mr])
        s = free_point(rng, c, r, (40.0, 400.0))
        e = free_point(rng, c, r, (800.0, 1160.0))
        out.append(Problem.create(s, e, c, r, BOUNDS))
    return out


def assert_same_answer(cached: object, plain: object, problem: Problem) -> None:
    from planners.types import Plan

    assert isinstance(cached, Plan) and isinstance(plain, Plan)
    assert cached.status is plain.status
    if plain.ok:
        scale = max(1.0, float(plain.info["optimum"]))
        assert abs(float(cached.info["optimum"]) - float(plain.info["optimum"])) <= 1e-9 * scale
        assert path_is_valid(cached.waypoints, problem)


@SETTINGS
@given(seeds)
def test_plans_over_a_vessel_sequence_are_the_plans_without_the_table(seed: int) -> None:
    tangents = StaticTangents()
    rng = np.random.default_rng(seed)
    for problem in frames(seed, 5):
        # a stretch first, then the whole leg in the same frame (AGP's exact repairs)
        mid = problem.start + rng.uniform(0.2, 0.8) * (problem.goal - problem.start)
        stretch = Problem.create(problem.start, mid, problem.centers, problem.radii, BOUNDS)
        for p in (stretch, problem):
            assert_same_answer(plan_optimal(p, tangents=tangents), plan_optimal(p), p)
    assert tangents.circles > 0  # the walls reached the table


def straight_edges(graph: TangentGraph) -> set[bytes]:
    """The graph's straight edges as their end points' bytes, in either direction."""
    straight = graph.span[: len(graph.u)] == 0.0
    u, v = graph.u[straight], graph.v[straight]
    out = set()
    for a, b in zip(graph.points[u], graph.points[v], strict=True):
        out.add(min(a.tobytes() + b.tobytes(), b.tobytes() + a.tobytes()))
    return out


def optimum(graph: TangentGraph) -> float:
    return float(dijkstra(graph.matrix(), directed=True, indices=0)[1])


@pytest.mark.parametrize("compiled", [False, True] if AVAILABLE else [False])
@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=seeds)
def test_the_graph_with_the_table_is_the_graph_from_scratch(compiled: bool, seed: int) -> None:
    """Over every circle the table's graph has the same straight edges (so the cull that the
    table's bitangents skip is implied by their segment test) and the same optimum; over a
    subset, a subgraph."""
    first, second = frames(seed, 2)
    tangents = StaticTangents(compiled)
    tangents.observe(first.centers, first.radii)
    tangents.observe(second.centers, second.radii)  # the walls are static now
    c, r = second.centers, second.radii
    steps = arc_steps(r, 10.0)
    s, e = second.start, second.goal
    table = tangents.given(c, r)
    moving = np.any(first.centers != second.centers, axis=1)
    assert table is not None
    np.testing.assert_array_equal(table.known, ~moving)
    np.testing.assert_array_equal(tangents.held(c, r), ~moving)
    plain = build_graph(s, e, c, r, steps, BOUNDS, compiled=compiled)
    cached = build_graph(s, e, c, r, steps, BOUNDS, compiled=compiled, given=table)
    assert plain is not None and cached is not None
    assert straight_edges(cached) == straight_edges(plain)
    assert len(cached.u) == len(plain.u) and len(cached.points) == len(plain.points)
    assert optimum(cached) == pytest.approx(optimum(plain), rel=1e-12)
    near = np.linalg.norm(c - s, axis=1) < 700.0  # a subset: a subgraph
    sub = tangents.given(c[near], r[near])
    part = build_graph(s, e, c[near], r[near], steps[near], BOUNDS, compiled=compiled, given=sub)
    whole = build_graph(s, e, c[near], r[near], steps[near], BOUNDS, compiled=compiled)
    assert part is not None and whole is not None
    assert straight_edges(part) <= straight_edges(whole)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seeds, st.integers(0, 60), st.floats(0.0, 1.0))
def test_the_masked_candidates_are_the_reference_ones_bit_for_bit(
    seed: int, n: int, share: float
) -> None:
    rng = np.random.default_rng(seed)
    c = rng.uniform(0.0, 1000.0, (n, 2))
    r = rng.uniform(1.0, 120.0, n)
    c[: n // 4] = c[n // 2 : n // 2 + n // 4]  # coincident and concentric circles
    s, e = rng.uniform(0.0, 1000.0, 2), rng.uniform(0.0, 1000.0, 2)
    known = rng.uniform(size=n) < share
    reference = _candidates_reference(s, e, c, r, known)
    whole = _candidates_reference(s, e, c, r)
    for compiled in (False, True) if AVAILABLE else (False,):
        for got, want in zip(_candidates(s, e, c, r, compiled, known), reference, strict=True):
            assert got.dtype == want.dtype and got.tobytes() == want.tobytes()
        unmasked = _candidates(s, e, c, r, compiled, np.zeros(n, dtype=np.bool_))
        for got, want in zip(unmasked, whole, strict=True):
            assert got.tobytes() == want.tobytes()
    ca, _, cb, _ = reference
    both = (ca >= 0) & known[np.maximum(ca, 0)] & known[cb]
    assert not both.any()  # no known–known pair is left
    wa, _, wb, _ = whole
    pair = (wa >= 0) & ~(known[np.maximum(wa, 0)] & known[wb])
    assert int(pair.sum()) + 4 * n == len(ca)  # and every other pair is


def barrier(gate: bool, cell: float) -> Problem:
    """S and E on either side of two discs (300, 500) and (700, 500) r = 80; with ``gate`` a
    disc of r = 150 between them (so their upper and lower bitangents are blocked); a small
    moving cell at x = ``cell`` far below."""
    c = [(300.0, 500.0), (700.0, 500.0), (cell, 950.0)]
    r = [80.0, 80.0, 10.0]
    if gate:
        c, r = [*c, (500.0, 500.0)], [*r, 150.0]
    return Problem.create((100.0, 500.0), (900.0, 500.0), c, r)


def test_a_static_circle_that_leaves_empties_the_table_and_the_plan_stays_optimal() -> None:
    """A table kept after the gate between two discs left would lack their bitangents (the
    gate blocked them), and the way between the discs would stay closed."""
    tangents = StaticTangents()
    for k, cell in enumerate((100.0, 130.0, 160.0)):  # the discs and the gate are static
        plan = plan_optimal(barrier(True, cell), tangents=tangents)
        assert plan.status is PlanStatus.EXACT
        assert tangents.circles == (0 if k == 0 else 3)
    problem = barrier(False, 190.0)
    cached, plain = plan_optimal(problem, tangents=tangents), plan_optimal(problem)
    assert tangents.resets == 1
    assert_same_answer(cached, plain, problem)
    assert cached.length < plan.length - 10.0  # through the open gate
    moved = Problem.create(  # a disc of the table moves by one ulp: the table empties again
        problem.start,
        problem.goal,
        np.vstack([problem.centers[:1] + [[0.0, 1e-13]], problem.centers[1:]]),
        problem.radii,
    )
    for p in (moved, moved):
        assert_same_answer(plan_optimal(p, tangents=tangents), plan_optimal(p), p)
    assert tangents.resets == 2


def test_a_second_problem_of_the_same_frame_does_not_take_moving_circles_for_static() -> None:
    rng = np.random.default_rng(7)
    wc, wr = walls(rng)
    mc, mr = cells(rng, 6)
    tangents = StaticTangents()
    for frame in range(3):
        mc = mc + 5.0
        c, r = np.vstack([wc, mc]), np.concatenate([wr, mr])
        s, e = free_point(rng, c, r, (40.0, 400.0)), free_point(rng, c, r, (800.0, 1160.0))
        mid = free_point(rng, c, r, (500.0, 700.0))
        for p in (Problem.create(s, mid, c, r, BOUNDS), Problem.create(s, e, c, r, BOUNDS)):
            assert_same_answer(plan_optimal(p, tangents=tangents), plan_optimal(p), p)
        assert not tangents.held(mc, mr).any()
        assert tangents.held(wc, wr).any() == (frame > 0)
    assert tangents.resets == 0  # no moving cell reached the table, so none left it
