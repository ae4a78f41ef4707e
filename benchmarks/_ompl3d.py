"""3D OMPL reference for ``parkour bench agp3d`` (optional ``bench`` extra: ``pip install ompl``).

An OMPL geometric planner (RRT* or Informed RRT*) in ``ob.RealVectorStateSpace(3)`` over the
same safety spheres as AGP 3D, wired by :mod:`benchmarks._ompl_common` (exact state and
segment–sphere motion validity, a fixed budget, the path-length objective), then OMPL's
``simplifySolution``; the result is re-validated with planners.geometry.

Not a benchmark command itself (leading underscore).
"""

from __future__ import annotations

from dataclasses import dataclass

from benchmarks._ompl_common import available, plan
from planners.geometry import path_is_valid, polyline_length
from planners.types import FloatArray, Problem

__all__ = ["Reference", "available", "solve_reference"]
PLANNERS = {"rrtstar": "RRTstar", "informed-rrtstar": "InformedRRTstar"}
SIMPLIFY_BUDGET_S = 0.2


@dataclass(frozen=True, slots=True)
class Reference:
    """One OMPL run: waypoints (J, 3) [px], length [px], planning + simplification [ms]."""

    planner: str
    waypoints: FloatArray
    length: float
    elapsed_ms: float
    valid: bool


def solve_reference(
    problem: Problem, planner: str = "informed-rrtstar", budget_s: float = 2.0, seed: int = 0
) -> Reference:
    """Plan a via-free 3D problem with OMPL for ``budget_s`` seconds, then simplify."""
    if planner not in PLANNERS:
        raise ValueError(f"unknown OMPL reference {planner!r}; choose from {', '.join(PLANNERS)}")
    solved = plan(problem, PLANNERS[planner], budget_s, SIMPLIFY_BUDGET_S, seed)
    pts = solved.simplified
    valid = len(pts) > 0 and path_is_valid(pts, problem)
    length = polyline_length(pts) if valid else float("inf")
    return Reference(planner, pts, length, solved.total_ms, valid)
