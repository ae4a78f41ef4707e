"""3D OMPL reference for ``parkour bench agp3d`` (optional ``bench`` extra: ``pip install ompl``).

An OMPL geometric planner (RRT* or Informed RRT*) in ``ob.RealVectorStateSpace(3)`` over the
same safety spheres as AGP 3D:

* state validity: outside every sphere (beyond :data:`planners.geometry.CLEARANCE_TOL`);
* a motion validator (``ob.MotionValidator`` subclass) with the exact segment–sphere
  distance, so no collision-checking resolution is involved;
* a fixed budget through ``ob.timedPlannerTerminationCondition``, the path-length objective,
  then OMPL's ``simplifySolution``; the result is re-validated with planners.geometry.

Not a benchmark command itself (leading underscore).  Seeded with ``ou.RNG.setSeed``.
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

PLANNERS = {"rrtstar": "RRTstar", "informed-rrtstar": "InformedRRTstar"}
SIMPLIFY_BUDGET_S = 0.2


def available() -> bool:
    """True when the ``ompl`` Python bindings can be imported."""
    return importlib.util.find_spec("ompl") is not None


@dataclass(frozen=True, slots=True)
class Reference:
    """One OMPL run: waypoints (J, 3) [px], length [px], planning + simplification [ms]."""

    planner: str
    waypoints: FloatArray
    length: float
    elapsed_ms: float
    valid: bool


def _box(problem: Problem) -> tuple[FloatArray, FloatArray]:
    """Sampling box [px]: the workspace bounds if given, else the scene's bounding box."""
    pts = np.vstack([problem.start, problem.goal])
    if problem.bounds is not None and len(problem.bounds) == 3:
        return np.minimum(pts.min(axis=0), 0.0), np.maximum(pts.max(axis=0), problem.bounds)
    allpts = np.vstack([pts, problem.centers])
    pad = float(problem.radii.max(initial=0.0))
    return allpts.min(axis=0) - pad, allpts.max(axis=0) + pad


def _space(problem: Problem) -> Any:
    from ompl import base as ob

    lo, hi = _box(problem)
    space = ob.RealVectorStateSpace(3)
    bounds = ob.RealVectorBounds(3)
    for k in range(3):
        bounds.setLow(k, float(lo[k]))
        bounds.setHigh(k, float(hi[k]))
    space.setBounds(bounds)
    return space


def _setup(problem: Problem, planner: str, seed: int) -> tuple[Any, tuple[Any, ...]]:
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    ou.setLogLevel(ou.LOG_NONE)
    ou.RNG.setSeed(seed)
    centers, radii = problem.centers, problem.radii
    space = _space(problem)
    ss = og.SimpleSetup(space)
    si = ss.getSpaceInformation()

    def is_valid(state: Any) -> bool:
        p = np.array([[state[0], state[1], state[2]]])
        return bool(point_clearance(p, centers, radii)[0] >= -CLEARANCE_TOL)

    class SphereMotionValidator(ob.MotionValidator):
        def checkMotion(self, s1: Any, s2: Any, *_: Any) -> bool:  # noqa: N802 (OMPL API)
            a = np.array([[s1[0], s1[1], s1[2]]])
            b = np.array([[s2[0], s2[1], s2[2]]])
            return not bool(segments_blocked(a, b, centers, radii)[0])

    ss.setStateValidityChecker(is_valid)
    validator = SphereMotionValidator(si)
    si.setMotionValidator(validator)
    start, goal = space.allocState(), space.allocState()
    for k in range(3):
        start[k], goal[k] = float(problem.start[k]), float(problem.goal[k])
    ss.setStartAndGoalStates(start, goal)
    ss.setOptimizationObjective(ob.PathLengthOptimizationObjective(si))
    ss.setPlanner(getattr(og, PLANNERS[planner])(si))
    ss.setup()
    return ss, (validator, start, goal, space, si)


def solve_reference(
    problem: Problem, planner: str = "informed-rrtstar", budget_s: float = 2.0, seed: int = 0
) -> Reference:
    """Plan a via-free 3D problem with OMPL for ``budget_s`` seconds, then simplify."""
    from ompl import base as ob

    if planner not in PLANNERS:
        raise ValueError(f"unknown OMPL reference {planner!r}; choose from {', '.join(PLANNERS)}")
    ss, keep_alive = _setup(problem, planner, seed)
    t0 = time.perf_counter()
    ss.solve(ob.timedPlannerTerminationCondition(budget_s))
    exact = bool(ss.haveExactSolutionPath())
    if exact:
        ss.simplifySolution(ob.timedPlannerTerminationCondition(SIMPLIFY_BUDGET_S))
    elapsed = (time.perf_counter() - t0) * 1e3
    pts = np.zeros((0, 3))
    if exact:
        states = ss.getSolutionPath().getStates()
        pts = np.array([[s[0], s[1], s[2]] for s in states], dtype=np.float64)
    valid = exact and path_is_valid(pts, problem)
    length = polyline_length(pts) if valid else float("inf")
    del ss, keep_alive
    gc.collect()  # release OMPL objects now (nanobind reports leaks at exit otherwise)
    return Reference(planner, pts, length, elapsed, valid)
