"""OMPL peers for ``parkour bench planners`` (optional ``bench`` extra: ``pip install ompl``).

RRTConnect, RRT*, Informed RRT* and BIT* from OMPL's Python bindings (ompl ≥ 2.0, nanobind)
plan over the same safety circles as our planners:

* a state validity checker: a state is valid iff it lies outside every zone (beyond
  :data:`planners.geometry.CLEARANCE_TOL`) — the same rule as :func:`endpoint_status`;
* a motion validator (``ob.MotionValidator`` subclass) with the exact segment–circle test,
  so no discretisation resolution is involved;
* the optimising planners get a fixed budget through ``ob.timedPlannerTerminationCondition``
  (the one-argument form, which polls the clock; ``solve(t)`` starts a polling thread);
  RRTConnect stops at its first solution (capped at the largest budget);
* the path-length objective, and lengths both raw and after OMPL's own ``simplifySolution``.

Not a benchmark command itself (leading underscore).  The validity callbacks run in Python,
which is how a Python user would wire OMPL to this scene; it dominates OMPL's runtime.
"""

from __future__ import annotations

import gc
import importlib.util
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from planners.geometry import (
    CLEARANCE_TOL,
    path_is_valid,
    point_clearance,
    polyline_length,
    segments_blocked,
)
from planners.types import FloatArray, Problem

#: Our name → OMPL geometric planner class.
PLANNERS = {
    "rrtconnect": "RRTConnect",
    "rrtstar": "RRTstar",
    "informed-rrtstar": "InformedRRTstar",
    "bitstar": "BITstar",
}
OPTIMISING = ("rrtstar", "informed-rrtstar", "bitstar")
BUDGETS_S = (0.05, 0.2, 1.0)
SIMPLIFY_BUDGET_S = 0.1


def available() -> bool:
    """True when the ``ompl`` Python bindings can be imported."""
    return importlib.util.find_spec("ompl") is not None


def peer_methods() -> list[str]:
    """Benchmark base methods, e.g. ``ompl-rrtstar-0.2s``; each run also reports the
    ``+simplify`` twin (the same run after OMPL's ``simplifySolution``)."""
    names = ["ompl-rrtconnect"]
    return names + [f"ompl-{p}-{b:g}s" for p in OPTIMISING for b in BUDGETS_S]


def parse_method(method: str) -> tuple[str, float]:
    """``ompl-rrtstar-0.2s`` → ("rrtstar", 0.2); RRTConnect gets the largest budget as cap."""
    body = method.removeprefix("ompl-")
    if body == "rrtconnect":
        return body, max(BUDGETS_S)
    name, _, budget = body.rpartition("-")
    if name not in OPTIMISING or not budget.endswith("s"):
        raise ValueError(f"unknown OMPL method {method!r}")
    return name, float(budget[:-1])


@dataclass(frozen=True, slots=True)
class PeerResult:
    """One OMPL run: waypoints [px], length [px], planning (+ simplification) time [ms]."""

    method: str
    waypoints: FloatArray
    length: float
    elapsed_ms: float
    valid: bool
    exact: bool


def _bounds(problem: Problem) -> tuple[FloatArray, FloatArray]:
    pts = np.vstack([problem.start, problem.goal])
    if problem.bounds is not None:
        return np.minimum(pts.min(axis=0), 0.0), np.maximum(pts.max(axis=0), problem.bounds[:2])
    allpts = np.vstack([pts, problem.centers])
    pad = float(problem.radii.max(initial=0.0))
    return allpts.min(axis=0) - pad, allpts.max(axis=0) + pad


def _setup(problem: Problem, planner: str, seed: int) -> tuple[Any, Any]:
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    ou.setLogLevel(ou.LOG_NONE)
    ou.RNG.setSeed(seed)
    centers, radii = problem.centers, problem.radii
    lo, hi = _bounds(problem)
    space = ob.RealVectorStateSpace(2)
    bounds = ob.RealVectorBounds(2)
    for k in range(2):
        bounds.setLow(k, float(lo[k]))
        bounds.setHigh(k, float(hi[k]))
    space.setBounds(bounds)
    ss = og.SimpleSetup(space)
    si = ss.getSpaceInformation()

    def is_valid(state: Any) -> bool:
        p = np.array([[state[0], state[1]]])
        return bool(point_clearance(p, centers, radii)[0] >= -CLEARANCE_TOL)

    class CircleMotionValidator(ob.MotionValidator):
        def checkMotion(self, s1: Any, s2: Any, *_: Any) -> bool:  # OMPL API name
            a = np.array([[s1[0], s1[1]]])
            b = np.array([[s2[0], s2[1]]])
            return not bool(segments_blocked(a, b, centers, radii)[0])

    ss.setStateValidityChecker(is_valid)
    validator = CircleMotionValidator(si)
    si.setMotionValidator(validator)
    start, goal = space.allocState(), space.allocState()
    for k in range(2):
        start[k], goal[k] = float(problem.start[k]), float(problem.goal[k])
    ss.setStartAndGoalStates(start, goal)
    ss.setOptimizationObjective(ob.PathLengthOptimizationObjective(si))
    ss.setPlanner(getattr(og, PLANNERS[planner])(si))
    ss.setup()
    return ss, (validator, start, goal, space, si)


def _path(ss: Any, problem: Problem) -> FloatArray:
    states = ss.getSolutionPath().getStates()
    pts = np.array([[s[0], s[1]] for s in states], dtype=np.float64)
    return pts if len(pts) else problem.start[None, :].copy()


def _result(method: str, pts: FloatArray, problem: Problem, elapsed_ms: float) -> PeerResult:
    exact = len(pts) >= 2
    valid = exact and path_is_valid(pts, problem)
    length = polyline_length(pts) if valid else float("inf")
    return PeerResult(method, pts, length, elapsed_ms, valid, exact)


def solve_peer(problem: Problem, method: str, seed: int = 0) -> tuple[PeerResult, PeerResult]:
    """Run one OMPL base ``method`` on a via-free 2D problem: (raw, simplified) results.

    The simplified result's time includes planning plus simplification [ms].
    """
    from ompl import base as ob

    planner, budget = parse_method(method)
    ss, keep_alive = _setup(problem, planner, seed)
    t0 = time.perf_counter()
    ss.solve(ob.timedPlannerTerminationCondition(budget))
    planned = (time.perf_counter() - t0) * 1e3
    empty = np.zeros((0, 2))
    exact = bool(ss.haveExactSolutionPath())
    raw = _path(ss, problem) if exact else empty
    if exact:
        ss.simplifySolution(ob.timedPlannerTerminationCondition(SIMPLIFY_BUDGET_S))
    total = (time.perf_counter() - t0) * 1e3
    simplified = _path(ss, problem) if exact else empty
    del ss, keep_alive
    gc.collect()  # release OMPL objects now (nanobind reports leaks at exit otherwise)
    return (
        _result(method, raw, problem, planned),
        _result(f"{method}+simplify", simplified, problem, total),
    )
