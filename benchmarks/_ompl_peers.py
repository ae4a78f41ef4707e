"""OMPL peers for ``parkour bench planners`` (optional ``bench`` extra: ``pip install ompl``).

RRTConnect, RRT*, Informed RRT* and BIT* from OMPL's Python bindings (ompl ≥ 2.0, nanobind)
plan over the same safety circles as our planners, wired by :mod:`benchmarks._ompl_common`
(exact state and motion validity, a fixed budget through ``ob.timedPlannerTerminationCondition``,
the path-length objective).  The optimising planners get the budget named in the method;
RRTConnect stops at its first solution (capped at the largest budget).  Lengths are reported
both raw and after OMPL's own ``simplifySolution``.

Not a benchmark command itself (leading underscore).
"""

from __future__ import annotations

from dataclasses import dataclass

from benchmarks._ompl_common import available, plan
from planners.geometry import path_is_valid, polyline_length
from planners.types import FloatArray, Problem

__all__ = ["PeerResult", "available", "parse_method", "peer_methods", "solve_peer"]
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


def _result(method: str, pts: FloatArray, problem: Problem, elapsed_ms: float) -> PeerResult:
    exact = len(pts) >= 2
    valid = exact and path_is_valid(pts, problem)
    length = polyline_length(pts) if valid else float("inf")
    return PeerResult(method, pts, length, elapsed_ms, valid, exact)


def solve_peer(problem: Problem, method: str, seed: int = 0) -> tuple[PeerResult, PeerResult]:
    """Run one OMPL base ``method`` on a via-free 2D problem: (raw, simplified) results.

    The simplified result's time includes planning plus simplification [ms].
    """
    planner, budget = parse_method(method)
    solved = plan(problem, PLANNERS[planner], budget, SIMPLIFY_BUDGET_S, seed)
    return (
        _result(method, solved.raw, problem, solved.planned_ms),
        _result(f"{method}+simplify", solved.simplified, problem, solved.total_ms),
    )
