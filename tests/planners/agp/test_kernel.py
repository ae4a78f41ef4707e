"""The compiled AGP 2D construction (planners.agp.kernel) against its pure-Python reference:
the same segment tests, the same ranked circles and the same nodes to the last bit, with and
without a termination condition, on random scenes."""

from __future__ import annotations

import math
from types import ModuleType
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from planners import jit
from planners.agp import construct as C
from planners.agp.scalar import Circles
from planners.geometry import CLEARANCE_TOL, insert_waypoints, point_clearance
from planners.types import Deadline, FloatArray, Problem
from tests.planners.strategies import coord, problems

SETTINGS = settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
finite = st.floats(allow_nan=False, allow_infinity=False)


def kernel() -> ModuleType:
    """The compiled module, imported (so compiled) at the first test that needs it."""
    from planners.agp import kernel

    return kernel


class Ticks:
    """A fake clock: each reading is one tick later."""

    def __init__(self) -> None:
        self.now = -1

    def __call__(self) -> float:
        self.now += 1
        return float(self.now)


@settings(max_examples=2000, deadline=None)
@given(finite, finite)
def test_py_hypot_is_pythons_hypot_to_the_bit(x: float, y: float) -> None:
    assert kernel().py_hypot(x, y) == math.hypot(x, y)


def test_py_hypot_on_many_pixel_differences() -> None:
    rng = np.random.default_rng(0)
    scale = rng.choice([1e-6, 1.0, 1e3], (20000, 1))
    for a, b in (rng.uniform(-3000.0, 3000.0, (20000, 2)) * scale).tolist():
        assert kernel().py_hypot(a, b) == math.hypot(a, b)


def test_py_hypot_across_the_exponents() -> None:
    """Every exponent, subnormals and the edges of the bit-read scale (2**±1021, 2**1022)."""
    rng = np.random.default_rng(1)
    exps = rng.integers(-1074, 1024, (20000, 2)).astype(float)
    pairs = (rng.uniform(-2.0, 2.0, (20000, 2)) * np.exp2(exps)).tolist()
    edges = [2.0**-1022, 2.0**-1021, 2.0**1021, 2.0**1022, 2.0**1023, 5e-324, 1.7e308]
    pairs += [(a * f, b) for a in edges for b in (0.0, 1.0, a) for f in (1.0, 0.75, 1.5)]
    for a, b in pairs:
        if math.isfinite(a) and math.isfinite(b):
            assert kernel().py_hypot(a, b) == math.hypot(a, b)


def _arrays(
    problem: Problem, alpha: float = 6.0
) -> tuple[FloatArray, FloatArray, np.ndarray, Circles]:
    """(scene, geo, ids) as the compiled loop's first step fills them, and the Circles."""
    k = kernel()
    s, e, c, r = problem.start, problem.goal, problem.centers, problem.radii
    line = C.ideal_line(s, e, c)
    assert line is not None and problem.bounds is not None
    idx, t = C.prune(s, e, c, r, alpha, line)
    scene = np.empty(k.SCENE_SIZE)
    scene[: k.TOL + 1] = (*s, *e, line.dd, *problem.bounds, CLEARANCE_TOL)
    geo = np.empty((k.GEO_ROWS, len(r) + len(idx)))
    depth = 8
    g = np.zeros(k.COUNTERS, dtype=np.int64)
    k.run(
        scene, geo, line.order, c, r, line.t, c[idx], r[idx], t,
        np.empty((depth, k.FRAME_INTS), dtype=np.int64), np.empty((depth, k.FRAME_FLOATS)),
        np.empty((depth, k.TRAIL_COLS)), np.empty(depth, dtype=np.int64), g,
        np.empty(len(idx), dtype=np.bool_), 0, 1,
    )  # fmt: skip
    return scene, geo, line.order, Circles(c, r, problem.bounds, s, e - s)


@SETTINGS
@given(problems(), st.lists(st.tuples(coord, coord, coord, coord), min_size=1, max_size=20))
def test_segment_tests_agree_with_the_scalar_reference(
    problem: Problem, segments: list[tuple[float, float, float, float]]
) -> None:
    k = kernel()
    if np.array_equal(problem.start, problem.goal):
        return
    scene, geo, ids, circles = _arrays(problem)
    keys, gaps = np.empty(k.FRAME_INTS, dtype=np.int64), np.empty(8)
    n = len(ids)
    for ax, ay, bx, by in segments + [(*problem.start, *problem.goal)]:
        for hint in (-1, 0) if n else (-1,):
            got = k.blocker(scene, geo, n, ax, ay, bx, by, hint)
            want = circles.blocker(ax, ay, bx, by, hint)
            assert (got < 0) == (want < 0)
            if got >= 0:  # a circle the segment really enters
                assert circles.blocker(ax, ay, bx, by, got) == got
        count = k.entered(scene, geo, ids, ax, ay, bx, by, keys, 0, gaps)
        assert keys[:count].tolist() == [i for _, i in circles.entered(ax, ay, bx, by)][:8]


def _both(
    problem: Problem, restore: bool, stop_at: int | None = None
) -> tuple[C.Construction, C.Construction]:
    s, e, c, r = problem.start, problem.goal, problem.centers, problem.radii
    idx, t = C.prune(s, e, c, r, 6.0)
    steps = None
    if restore:
        steps = C.step_budget(len(idx))
        idx, t = C.order_all(s, e, c)
    runs = []
    for build in (C.construct, C.construct_reference):
        stop = None if stop_at is None else Deadline(float(stop_at), Ticks())
        runs.append(build(s, e, c[idx], r[idx], t, (c, r), problem.bounds, steps, stop))
    return runs[0], runs[1]


def _same(a: C.Construction, b: C.Construction) -> None:
    assert (a.complete, a.stopped) == (b.complete, b.stopped)
    assert a.nodes.shape == b.nodes.shape and a.nodes.dtype == b.nodes.dtype
    assert np.array_equal(a.nodes, b.nodes)  # to the last bit


@SETTINGS
@given(problems(), st.booleans())
def test_the_compiled_construction_is_the_reference_one(problem: Problem, restore: bool) -> None:
    if np.array_equal(problem.start, problem.goal):
        return
    _same(*_both(problem, restore))


@SETTINGS
@given(problems(max_circles=60), st.booleans(), st.integers(0, 60))
def test_a_termination_condition_stops_both_at_the_same_step(
    problem: Problem, restore: bool, ticks: int
) -> None:
    if np.array_equal(problem.start, problem.goal):
        return
    _same(*_both(problem, restore, ticks))


def test_unbounded_scenes_and_no_circles() -> None:
    rng = np.random.default_rng(5)
    for n in (0, 1, 40):
        c = rng.uniform(0.0, 2000.0, (n, 2))
        r = rng.uniform(20.0, 120.0, n)
        s, e = np.array([-50.0, 1000.0]), np.array([2050.0, 1010.0])
        free = np.linalg.norm(c - s, axis=1) > r + 1.0
        free &= np.linalg.norm(c - e, axis=1) > r + 1.0
        problem = Problem.create(s, e, c[free], r[free])
        for restore in (False, True):
            _same(*_both(problem, restore))


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.tuples(coord, coord), min_size=2, max_size=30),
    st.sampled_from([0.5, 3.0, 10.0, 37.5, 1e9]),
)
def test_waypoints_are_insert_waypoints_to_the_bit(
    points: list[tuple[float, float]], spacing: float
) -> None:
    nodes = np.array(points)
    got, want = kernel().waypoints(nodes, spacing), insert_waypoints(nodes, spacing)
    assert got.shape == want.shape and np.array_equal(got, want)


@SETTINGS
@given(problems(), coord, coord)
def test_clearance_is_point_clearance_to_the_bit(problem: Problem, x: float, y: float) -> None:
    got = kernel().clearance(problem.centers, problem.radii, x, y)
    assert got == point_clearance(np.array([[x, y]]), problem.centers, problem.radii)[0]


@pytest.mark.parametrize(
    "error",
    [RuntimeError("cannot cache function: no locator available"), OSError(28, "No space left")],
)
def test_a_compile_without_a_writable_cache_falls_back_to_memory(
    monkeypatch: pytest.MonkeyPatch, error: Exception
) -> None:
    import numba

    real = numba.njit

    def no_cache(*args: Any, **kwargs: Any) -> Any:
        if kwargs.get("cache"):
            raise error
        return real(*args, **kwargs)

    monkeypatch.setattr(numba, "njit", no_cache)

    def twice(x: float) -> float:
        return 2.0 * x

    assert jit.compiled("f8(f8)")(twice)(1.5) == 3.0
