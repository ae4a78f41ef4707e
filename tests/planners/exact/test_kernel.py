"""The compiled tests of the tangent graph (planners.exact.kernel) against their numpy
references: the same segment verdicts, arc verdicts and whole graphs to the last bit, and a
pair sweep that misses no pair within reach."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.sparse.csgraph import dijkstra

from planners.exact.optimal import _polyline, _trace, arc_steps
from planners.exact.visibility import (
    Neighbours,
    SegmentTest,
    TangentGraph,
    _arcs_free,
    _arcs_free_reference,
    _blockers,
    arc_vertices,
    build_graph,
    near_pairs,
    segments_free,
    segments_free_reference,
)
from planners.geometry import CLEARANCE_TOL, binding_bounds, segments_blocked
from planners.types import FloatArray, Problem
from tests.planners.scenes import random_problems
from tests.planners.strategies import problems

SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
seeds = st.integers(0, 2**32 - 1)


def all_pairs(c: FloatArray) -> Neighbours:
    """Every ordered pair (i, j), i ≠ j, with its distance and direction (all n² pairs)."""
    i, j = np.nonzero(~np.eye(len(c), dtype=bool))
    rel = c[j] - c[i]
    dist, phi = np.linalg.norm(rel, axis=1), np.arctan2(rel[:, 1], rel[:, 0])
    return Neighbours(i.astype(np.int64), j.astype(np.int64), dist, phi)


def grazing_segments(
    rng: np.random.Generator, c: FloatArray, r: FloatArray, k: int
) -> tuple[FloatArray, FloatArray]:
    """Segments tangent to a circle at r − tol + {−2, −1, 0, 1, 2} ulps-ish offsets (the
    verdict's boundary), plus random, degenerate and axis-parallel ones."""
    i = rng.integers(0, len(r), k)
    theta = rng.uniform(0.0, 2.0 * np.pi, k)
    n = np.stack([np.cos(theta), np.sin(theta)], axis=1)
    scale = 1.0 + rng.choice([-2e-16, 0.0, 2e-16, 1e-12], k)
    off = ((r[i] - CLEARANCE_TOL) * scale)[:, None]
    foot = c[i] + off * n
    half = rng.uniform(0.0, 800.0, (k, 1)) * np.stack([-n[:, 1], n[:, 0]], axis=1)
    a, b = foot - half, foot + rng.uniform(0.0, 1.0, (k, 1)) * half
    m = k // 4
    a[:m], b[:m] = rng.uniform(-300.0, 2300.0, (m, 2)), rng.uniform(-300.0, 2300.0, (m, 2))
    b[m : 2 * m] = a[m : 2 * m]  # zero-length
    b[2 * m : 3 * m, 0] = a[2 * m : 3 * m, 0]  # vertical
    return a, b


@SETTINGS
@given(problems(max_circles=80), seeds)
def test_the_compiled_segment_test_gives_the_reference_verdicts(
    problem: Problem, seed: int
) -> None:
    c, r = problem.centers, problem.radii
    if len(r) == 0:
        return
    a, b = grazing_segments(np.random.default_rng(seed), c, r, 200)
    expected = segments_free_reference(a, b, c, r)
    np.testing.assert_array_equal(segments_free(a, b, c, r), expected)
    np.testing.assert_array_equal(expected, ~segments_blocked(a, b, c, r))


def test_the_compiled_segment_test_sees_circles_far_outside_the_first_cell() -> None:
    # one huge circle among small ones (cells sized by the mean radius) and segments
    # crossing the grid's box from far outside it
    rng = np.random.default_rng(3)
    c = np.vstack([[1000.0, 1000.0], rng.uniform(0.0, 2000.0, (40, 2))])
    r = np.concatenate([[600.0], rng.uniform(2.0, 10.0, 40)])
    a = rng.uniform(-5000.0, 7000.0, (500, 2))
    b = rng.uniform(-5000.0, 7000.0, (500, 2))
    expected = segments_free_reference(a, b, c, r)
    assert 50 < int(expected.sum()) < 450
    np.testing.assert_array_equal(SegmentTest(c, r).free_until(a, b, None), expected)


@SETTINGS
@given(problems(max_circles=80), seeds)
def test_the_compiled_arc_test_gives_the_reference_verdicts(problem: Problem, seed: int) -> None:
    c, r = problem.centers, problem.radii
    if len(r) < 2:
        return
    rng = np.random.default_rng(seed)
    margin = rng.choice([-1e-3, 0.0, 0.03], len(r))
    blockers = _blockers(r, margin, all_pairs(c))
    k = 300
    circle = rng.integers(0, len(r), k).astype(np.int64)
    start = rng.uniform(-7.0, 7.0, k)
    span = np.where(rng.random(k) < 0.2, 0.0, rng.uniform(0.0, 2.0 * np.pi, k))
    expected = _arcs_free_reference(circle, start, span, blockers, len(r))
    np.testing.assert_array_equal(_arcs_free(circle, start, span, blockers, len(r)), expected)


@SETTINGS
@given(problems(max_circles=80), st.floats(0.0, 40.0))
def test_the_pair_sweep_finds_every_pair_within_reach(problem: Problem, reach: float) -> None:
    c, r = problem.centers, problem.radii
    found = near_pairs(c, r, reach)
    every = all_pairs(c)
    close = every.dist < r[every.i] + r[every.j] + reach
    want = set(zip(every.i[close].tolist(), every.j[close].tolist(), strict=True))
    got = list(zip(found.i.tolist(), found.j.tolist(), strict=True))
    assert want <= set(got) and len(got) == len(set(got))
    assert all(i != j for i, j in got)
    # and the pair geometry is the reference's, pair by pair
    index = {p: k for k, p in enumerate(zip(every.i.tolist(), every.j.tolist(), strict=True))}
    rows = np.array([index[p] for p in got], dtype=np.int64)
    np.testing.assert_array_equal(found.dist, every.dist[rows])
    np.testing.assert_array_equal(found.phi, every.phi[rows])


def assert_same_graph(problem: Problem) -> None:
    keep = problem.radii > CLEARANCE_TOL
    c, r = problem.centers[keep], problem.radii[keep]
    if len(r) == 0:
        return
    steps = arc_steps(r, 10.0)
    box = binding_bounds(problem)
    fast = build_graph(problem.start, problem.goal, c, r, steps, box)
    slow = build_graph(problem.start, problem.goal, c, r, steps, box, compiled=False)
    assert fast is not None and slow is not None
    for name in ("points", "circle", "angle", "u", "v", "weight", "span"):
        np.testing.assert_array_equal(getattr(fast, name), getattr(slow, name), err_msg=name)


@SETTINGS
@given(problems(max_circles=80))
def test_the_compiled_graph_is_the_reference_graph(problem: Problem) -> None:
    assert_same_graph(problem)


def test_the_compiled_graph_is_the_reference_graph_on_seeded_and_unbounded_scenes() -> None:
    for problem in random_problems(30, 11):
        assert_same_graph(problem)
        assert_same_graph(
            Problem.create(problem.start, problem.goal, problem.centers, problem.radii)
        )


def polyline_per_arc(
    graph: TangentGraph, path: list[int], c: FloatArray, r: FloatArray, steps: FloatArray
) -> FloatArray:
    """The path's polyline arc by arc (the way it was built before the arcs were batched)."""
    parts = [graph.points[:1]]
    for x, y in zip(path[:-1], path[1:], strict=True):
        k = int(graph.circle[x])
        if k >= 0 and k == graph.circle[y]:
            fwd = (graph.u == x) & (graph.v == y)
            w = np.where(fwd | ((graph.u == y) & (graph.v == x)), graph.weight, np.inf)
            e = int(np.argmin(w))
            span = float(graph.span[e] if fwd[e] else -graph.span[e])
            parts.append(arc_vertices(c[k], r[k], graph.angle[x], span, steps[k]))
        parts.append(graph.points[y : y + 1])
    return np.vstack(parts)


def test_the_batched_arc_polygons_are_the_per_arc_ones() -> None:
    arcs = 0
    for problem in random_problems(40, 23):
        c, r = problem.centers, problem.radii
        steps = arc_steps(r, 10.0)
        graph = build_graph(problem.start, problem.goal, c, r, steps, binding_bounds(problem))
        if graph is None or len(r) == 0:
            continue
        dist, pred = dijkstra(graph.matrix(), directed=True, indices=0, return_predecessors=True)
        if not np.isfinite(dist[1]):
            continue
        path = _trace(pred, 1)
        arcs += sum(
            graph.circle[x] >= 0 and graph.circle[x] == graph.circle[y]
            for x, y in zip(path[:-1], path[1:], strict=True)
        )
        np.testing.assert_array_equal(
            _polyline(graph, path, c, r, steps), polyline_per_arc(graph, path, c, r, steps)
        )
    assert arcs >= 40
