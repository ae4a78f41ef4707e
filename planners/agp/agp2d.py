"""Analytic Geometry-based Planner, 2D (paper Algorithm 3 "2D Analytic Geometry Planner").

AGP prunes the safety circles by projection onto the ideal line S→E and a strip of
half-width α·r_i (Eqs. 3–4), orders them by the projection parameter t, and advances nodes
across the perpendicular family using tangents to the two nearest circles (Eq. 8).  The
node construction and every choice made where Algorithm 3 is open are documented in
:mod:`planners.agp.construct`.  Waypoints are inserted with spacing h [px] (endpoints
included); operator waypoints run as sequential AGP legs (Supplementary Text,
"Modification of the AGP solution path"); per-obstacle inflation δ(i) is already part of
``Problem.radii`` (r_i' = r_i + δ(i)).

Statuses.  The construction can ``break`` early, and pruning only selects the circles that
drive it: every segment it accepts (and the last one, to E) passes the exact segment–circle
test against *all* safety zones (:class:`planners.agp.scalar.Circles`, the predicate of
:func:`planners.geometry.segments_blocked`), so a complete construction is valid as it stands
and is not tested a second time (the stitched path of an exact-planner repair is):

1. ``exact``: the construction with pruning is complete and valid as it stands;
2. ``repaired``: a repair made it valid, tried in this order —
   (a) restore every pruned obstacle and rebuild, within the first run's step budget
   (:func:`planners.agp.construct.step_budget` of the kept circles: searching all N circles
   with a 4·N budget cost seconds at n = 200 before the optimal repair ran anyway);
   (b) re-plan only the offending stretch of the first construction with
   :func:`planners.exact.optimal.plan_optimal`; (c) the optimal planner for the whole leg;
3. ``infeasible``: before the optimal repairs (b, c) the separation test
   (:mod:`planners.separation`) proves that zones cut S from E, so the exact searches that
   would fail are not run;
4. ``timeout``: :meth:`AGPPlanner.plan_until`'s termination condition expired (asked at
   every construction step, before each repair and inside the exact planner); no path is
   returned, never a partial one;
5. ``failed``: nothing valid was found; ``start_/goal_in_collision`` for endpoints inside
   a zone (planners.geometry.endpoint_status).

The construction loop, the endpoint test and the waypoint insertion run compiled
(:mod:`planners.agp.kernel`, Numba) when Numba is installed, with the same results to the
last bit as their Python references (:func:`planners.agp.construct.construct_reference`,
:func:`planners.geometry.endpoint_status`, :func:`planners.geometry.insert_waypoints`).

The output is deterministic (no randomness, stable sorts).  AGP 3D plans its slices through
the lean entry :func:`solve_slice` (same construction and statuses, no waypoints, the exact
validity check left to the caller's 3D test).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planners.agp.construct import (
    Construction,
    compiled_kernel,
    construct,
    ideal_line,
    order_all,
    prune,
    step_budget,
)
from planners.agp.jit import AVAILABLE
from planners.exact.optimal import plan_optimal
from planners.geometry import (
    CLEARANCE_TOL,
    endpoint_status,
    insert_waypoints,
    point_clearance,
    polyline_length,
    segment_clearances,
)
from planners.registry import PlannerOptions
from planners.separation import proves_infeasible
from planners.sequential import plan_through_via
from planners.types import (
    FloatArray,
    Plan,
    PlanStatus,
    Problem,
    TerminationCondition,
    failed_plan,
    stopwatch,
)

NAME = "agp"


def plan_agp(
    problem: Problem,
    *,
    alpha: float = 6.0,
    spacing: float = 10.0,
    until: TerminationCondition | None = None,
) -> Plan:
    """Plan S→(via…)→E with AGP 2D; see the module docstring for statuses.  ``until`` stops
    the planner with TIMEOUT once it expires."""
    if problem.dim != 2:
        raise ValueError("plan_agp is the 2D planner; 3D scenes need AGP 3D")
    if alpha <= 0 or spacing <= 0:
        raise ValueError("alpha and spacing must be positive")
    return plan_through_via(problem, NAME, lambda leg: _plan_leg(leg, alpha, spacing, until))


def kept_obstacles(problem: Problem, alpha: float = 6.0) -> np.ndarray:
    """Indices of the obstacles that survive pruning for S→E (for plots), sorted by t."""
    idx, _ = prune(problem.start, problem.goal, problem.centers, problem.radii, alpha)
    return idx


def _plan_leg(
    problem: Problem, alpha: float, spacing: float, stop: TerminationCondition | None
) -> Plan:
    with stopwatch() as elapsed:
        bad = _endpoint_status(problem)
        if bad is not None:
            return failed_plan(NAME, problem, bad, elapsed())
        nodes, path, status, info = _solve(problem, alpha, spacing, stop=stop)
        if nodes is None:
            return failed_plan(NAME, problem, status, elapsed())
        waypoints = _waypoints(nodes, spacing) if path is None else path
        length = polyline_length(waypoints)
    return Plan(NAME, status, nodes, waypoints, length, elapsed(), info)


def _endpoint_status(problem: Problem) -> PlanStatus | None:
    """:func:`planners.geometry.endpoint_status`, compiled when Numba is installed."""
    if not AVAILABLE:  # pragma: no cover - numba is a pinned dependency
        return endpoint_status(problem)
    k = compiled_kernel()
    c = np.ascontiguousarray(problem.centers, dtype=np.float64).reshape(-1, 2)
    r = np.ascontiguousarray(problem.radii, dtype=np.float64)
    for point, status in (
        (problem.start, PlanStatus.START_IN_COLLISION),
        (problem.goal, PlanStatus.GOAL_IN_COLLISION),
    ):
        if k.clearance(c, r, float(point[0]), float(point[1])) < -CLEARANCE_TOL:
            return status
    return None


def _waypoints(nodes: FloatArray, spacing: float) -> FloatArray:
    """:func:`planners.geometry.insert_waypoints`, compiled when Numba is installed."""
    if not AVAILABLE:  # pragma: no cover - numba is a pinned dependency
        return insert_waypoints(nodes, spacing)
    if len(nodes) < 2 or spacing <= 0:
        return insert_waypoints(nodes, spacing)  # a copy, or its ValueError
    return compiled_kernel().waypoints(np.ascontiguousarray(nodes, dtype=np.float64), spacing)


#: (nodes or None when failed, waypoints or None for "insert them along the nodes", status,
#: info); the status of a failure is FAILED, INFEASIBLE or TIMEOUT
Solution = tuple[FloatArray | None, FloatArray | None, PlanStatus, dict[str, float | int | str]]


def solve_slice(
    problem: Problem, alpha: float, *, optimal_repair: bool
) -> tuple[FloatArray, FloatArray, PlanStatus, str] | None:
    """Lean AGP 2D leg for AGP 3D slices: (nodes, path, status, repair) or None if failed.

    No endpoint test (the caller decides it in 3D), no waypoint insertion, no Plan; the
    statuses and repairs are those of :func:`plan_agp`, except that the optimal-planner
    repairs run only with ``optimal_repair`` (else such a leg counts as failed).  ``path`` is
    the polyline to validate and lift (the nodes, or the repaired arc-sampled path); the
    caller must validate it exactly in 3D, as AGP 3D does against every sphere.
    """
    nodes, path, status, info = _solve(problem, alpha, np.inf, optimal_repair)
    if nodes is None:
        return None
    return nodes, nodes if path is None else path, status, str(info.get("repair", "none"))


def _solve(
    problem: Problem,
    alpha: float,
    spacing: float,
    optimal_repair: bool = True,
    *,
    stop: TerminationCondition | None = None,
) -> Solution:
    s, e, c, r = problem.start, problem.goal, problem.centers, problem.radii
    line = ideal_line(s, e, c)
    idx, t = prune(s, e, c, r, alpha, line)
    info: dict[str, float | int | str] = {"kept": len(idx)}
    if line is None:
        return np.vstack([s, e]), None, PlanStatus.EXACT, info
    first = construct(s, e, c[idx], r[idx], t, (c, r), problem.bounds, stop=stop, line=line)
    if first.stopped:
        return None, None, PlanStatus.TIMEOUT, info
    if first.complete:  # every segment passed the loop's exact test against every zone
        info["repair"] = "none"
        return first.nodes, None, PlanStatus.EXACT, info
    idx_all, t_all = order_all(s, e, c, line)
    steps = step_budget(len(idx))  # the first run's budget: a dead end is not searched twice
    restored = construct(
        s, e, c[idx_all], r[idx_all], t_all, (c, r), problem.bounds, steps, stop=stop, line=line
    )
    if restored.stopped:
        return None, None, PlanStatus.TIMEOUT, info
    if restored.complete:
        info["repair"] = "restore-pruned"
        return restored.nodes, None, PlanStatus.REPAIRED, info
    if not optimal_repair:
        return None, None, PlanStatus.FAILED, info
    if stop is not None and stop.expired():
        return None, None, PlanStatus.TIMEOUT, info
    if proves_infeasible(problem):  # the exact repairs below would search in vain
        return None, None, PlanStatus.INFEASIBLE, info
    return _repair_with_optimal(problem, first, spacing, info, stop)


def _repair_with_optimal(
    problem: Problem,
    first: Construction,
    spacing: float,
    info: dict[str, float | int | str],
    stop: TerminationCondition | None,
) -> Solution:
    """Re-plan the offending stretch with the exact planner, else the whole leg (the caller
    has ruled out a separated leg, so the whole-leg search skips the separation test)."""
    stretch = _offending_stretch(first, problem)
    if stretch is not None:
        a, b = stretch
        head = first.nodes[: a + 1]
        tail = first.nodes[b:] if b < len(first.nodes) else problem.goal[None, :]
        sub = Problem(head[-1], tail[0], problem.centers, problem.radii, problem.bounds)
        mid = plan_optimal(sub, spacing=spacing, until=stop)
        if mid.status is PlanStatus.TIMEOUT:
            return None, None, PlanStatus.TIMEOUT, info
        if mid.ok:
            v = np.vstack([head[:-1], mid.nodes, tail[1:]])
            w = np.vstack(
                [
                    insert_waypoints(head, spacing)[:-1],
                    mid.waypoints[:-1],
                    insert_waypoints(tail, spacing),
                ]
            )
            if segment_clearances(w, problem.centers, problem.radii).min() >= -CLEARANCE_TOL:
                info["repair"] = "optimal-stretch"
                return v, w, PlanStatus.REPAIRED, info
    whole = plan_optimal(problem, spacing=spacing, until=stop, prove_infeasible=False)
    if not whole.ok:
        status = PlanStatus.TIMEOUT if whole.status is PlanStatus.TIMEOUT else PlanStatus.FAILED
        return None, None, status, info
    info["repair"] = "optimal"
    return whole.nodes, whole.waypoints, PlanStatus.REPAIRED, info


def _offending_stretch(first: Construction, problem: Problem) -> tuple[int, int] | None:
    """Node indices (a, b) bracketing every bad segment, both outside all zones.

    ``b == len(nodes)`` stands for E when the construction stopped early.
    """
    nodes = first.nodes
    if len(nodes) < 2:
        return 0, len(nodes)
    seg = segment_clearances(nodes, problem.centers, problem.radii) < -CLEARANCE_TOL
    pts_ok = point_clearance(nodes, problem.centers, problem.radii) >= -CLEARANCE_TOL
    bad = np.flatnonzero(seg)
    lo = int(bad[0]) if len(bad) else len(nodes) - 1
    hi = int(bad[-1]) + 1 if len(bad) else len(nodes)
    if not first.complete:
        hi = len(nodes)
    while lo > 0 and not pts_ok[lo]:
        lo -= 1
    while hi < len(nodes) and not pts_ok[hi]:
        hi += 1
    if lo == 0 and hi >= len(nodes):
        return None  # the stretch is the whole leg
    return lo, hi


@dataclass(frozen=True, slots=True)
class AGPPlanner:
    """AGP 2D as a :class:`planners.types.Planner` and a
    :class:`planners.types.BudgetedPlanner`.  Building one loads the compiled construction
    (:func:`planners.agp.construct.compiled_kernel`), so that no plan pays for it: a frame
    budget is CPU time, and a first plan that loaded the kernel would run out of it."""

    alpha: float = 6.0
    spacing: float = 10.0
    name: str = NAME

    def __post_init__(self) -> None:
        if AVAILABLE:
            compiled_kernel()

    def plan(self, problem: Problem) -> Plan:
        return plan_agp(problem, alpha=self.alpha, spacing=self.spacing)

    def plan_until(self, problem: Problem, deadline: TerminationCondition) -> Plan:
        return plan_agp(problem, alpha=self.alpha, spacing=self.spacing, until=deadline)


def make(options: PlannerOptions) -> AGPPlanner:
    """Registry factory (planners.registry)."""
    return AGPPlanner(alpha=options.alpha, spacing=options.spacing)
