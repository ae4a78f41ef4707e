"""OMPL wiring shared by the 2D peers and the 3D reference (optional ``bench`` extra: ompl).

One dimension-generic plan over a problem's safety circles or spheres, in
``ob.RealVectorStateSpace(d)`` with d = ``len(problem.start)``:

* sampling box: the workspace bounds if given (extended to hold start and goal), else the
  scene's bounding box padded by the largest radius [px];
* state validity: outside every zone (beyond :data:`planners.geometry.CLEARANCE_TOL`), the same
  rule as :func:`planners.geometry.endpoint_status`;
* an ``ob.MotionValidator`` subclass with the exact segment–zone test, so no collision-checking
  resolution is involved;
* the path-length objective, a fixed budget through the one-argument
  ``ob.timedPlannerTerminationCondition`` (it polls the clock; ``solve(t)`` starts a polling
  thread), then OMPL's own ``simplifySolution`` under its own budget.

Seeded with ``ou.RNG.setSeed``.  The validity callbacks run in Python, which is how a Python
user would wire OMPL to this scene; they dominate OMPL's runtime.  Not a benchmark command
itself (leading underscore).
"""

from __future__ import annotations

import gc
import importlib.util
import operator
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from planners.geometry import CLEARANCE_TOL, point_clearance, segments_blocked
from planners.types import FloatArray, Problem


def available() -> bool:
    """True when the ``ompl`` Python bindings can be imported."""
    return importlib.util.find_spec("ompl") is not None


@dataclass(frozen=True, slots=True)
class Solved:
    """One OMPL plan: paths (J, d) [px], empty (0, d) without an exact solution; times [ms]."""

    raw: FloatArray  # as planned
    simplified: FloatArray  # after ``simplifySolution``
    planned_ms: float
    total_ms: float  # planning + simplification


def sampling_box(problem: Problem) -> tuple[FloatArray, FloatArray]:
    """(low, high) corners of the sampling box [px]."""
    dim = len(problem.start)
    pts = np.vstack([problem.start, problem.goal])
    if problem.bounds is not None and len(problem.bounds) >= dim:
        return np.minimum(pts.min(axis=0), 0.0), np.maximum(pts.max(axis=0), problem.bounds[:dim])
    allpts = np.vstack([pts, problem.centers])
    pad = float(problem.radii.max(initial=0.0))
    return allpts.min(axis=0) - pad, allpts.max(axis=0) + pad


def _space(problem: Problem) -> Any:
    from ompl import base as ob

    dim = len(problem.start)
    lo, hi = sampling_box(problem)
    space = ob.RealVectorStateSpace(dim)
    bounds = ob.RealVectorBounds(dim)
    for k in range(dim):
        bounds.setLow(k, float(lo[k]))
        bounds.setHigh(k, float(hi[k]))
    space.setBounds(bounds)
    return space


def _setup(problem: Problem, planner_class: str, seed: int) -> tuple[Any, tuple[Any, ...]]:
    """A set-up ``og.SimpleSetup`` and the objects it needs alive while it plans."""
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    ou.setLogLevel(ou.LOG_NONE)
    ou.RNG.setSeed(seed)
    dim = len(problem.start)
    centers, radii = problem.centers, problem.radii
    coords = operator.itemgetter(*range(dim))  # an OMPL state → its d coordinates
    space = _space(problem)
    ss = og.SimpleSetup(space)
    si = ss.getSpaceInformation()

    def is_valid(state: Any) -> bool:
        p = np.array([coords(state)])
        return bool(point_clearance(p, centers, radii)[0] >= -CLEARANCE_TOL)

    class ZoneMotionValidator(ob.MotionValidator):  # type: ignore[misc]  # OMPL is untyped
        def checkMotion(self, s1: Any, s2: Any, *_: Any) -> bool:  # noqa: N802 (OMPL API)
            a, b = np.array([coords(s1)]), np.array([coords(s2)])
            return not bool(segments_blocked(a, b, centers, radii)[0])

    ss.setStateValidityChecker(is_valid)
    validator = ZoneMotionValidator(si)
    si.setMotionValidator(validator)
    start, goal = space.allocState(), space.allocState()
    for k in range(dim):
        start[k], goal[k] = float(problem.start[k]), float(problem.goal[k])
    ss.setStartAndGoalStates(start, goal)
    ss.setOptimizationObjective(ob.PathLengthOptimizationObjective(si))
    ss.setPlanner(getattr(og, planner_class)(si))
    ss.setup()
    return ss, (validator, start, goal, space, si)


def _path(ss: Any, problem: Problem) -> FloatArray:
    coords = operator.itemgetter(*range(len(problem.start)))
    pts = np.array([coords(s) for s in ss.getSolutionPath().getStates()], dtype=np.float64)
    return pts if len(pts) else problem.start[None, :].copy()


def plan(
    problem: Problem, planner_class: str, budget_s: float, simplify_s: float, seed: int = 0
) -> Solved:
    """Plan a via-free problem with OMPL's ``og.<planner_class>`` for ``budget_s`` [s], then
    simplify for at most ``simplify_s`` [s] (only after an exact solution)."""
    from ompl import base as ob

    ss, keep_alive = _setup(problem, planner_class, seed)
    t0 = time.perf_counter()
    ss.solve(ob.timedPlannerTerminationCondition(budget_s))
    planned = (time.perf_counter() - t0) * 1e3
    empty = np.zeros((0, len(problem.start)))
    exact = bool(ss.haveExactSolutionPath())
    raw = _path(ss, problem) if exact else empty
    if exact:
        ss.simplifySolution(ob.timedPlannerTerminationCondition(simplify_s))
    total = (time.perf_counter() - t0) * 1e3
    simplified = _path(ss, problem) if exact else empty
    del ss, keep_alive
    gc.collect()  # release OMPL objects now (nanobind reports leaks at exit otherwise)
    return Solved(raw, simplified, planned, total)
