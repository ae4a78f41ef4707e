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
4. ``timeout``: :meth:`AGPPlanner.plan_until`'s termination condition expired (asked
   every :data:`planners.agp.construct.STOP_EVERY` construction steps, before each repair
   and inside the exact planner); no path is returned, never a partial one;
5. ``failed``: nothing valid was found; ``start_/goal_in_collision`` for endpoints inside
   a zone (planners.geometry.endpoint_status).

The construction loop, the endpoint test and the waypoint insertion run compiled
(:mod:`planners.agp.kernel`, Numba) when Numba is installed, with the same results to the
last bit as their Python references (:func:`planners.agp.construct.construct_reference`,
:func:`planners.geometry.endpoint_status`, :func:`planners.geometry.insert_waypoints`).

Modes (:class:`Mode`).  ``faithful`` (registry name ``agp-faithful``) is Algorithm 3 with the
repairs above, and gives the plans of the stored references
(``tests/planners/agp/test_reference_plans.py``) unchanged.  ``short`` (the default, registry
name ``agp``) deviates from Algorithm 3 in documented ways, for shorter paths and a cheaper
repair (issue 15; figures in ``docs/benchmarks.md``, "Issue 15: AGP's length and its tail"):

* every path is pulled taut (:func:`planners.agp.shorten.shortcut`, then
  :func:`planners.agp.shorten.relax`): Algorithm 3 puts every node on a perpendicular line
  L_j, so its path zig-zags between the lines; the passes take only clear segments, so the
  path stays valid and never gets longer;
* the forward construction is the faithful mode's first one (same circles, same budget), and
  when it completes the same loop also runs on the reversed leg E→S (the same kept circles,
  in reverse order, t ↦ 1 − t; ``REVERSE_BUDGET_PER_CIRCLE`` steps per driving circle); the
  shorter taut path wins (status ``exact``, ``info["direction"]``).  The greedy advance picks
  each cluster's side by the shortest step, so one direction often wraps a cluster that the
  other passes.  So a leg that Algorithm 3 completes without a repair never gets a longer
  path than Algorithm 3's;
* when the forward construction does not complete, the separation test runs first
  (``infeasible``; compiled, tens of µs, so a blocked leg no longer pays for a grid search
  that must fail), then the coarse grid search :func:`planners.agp.shorten.grid_path` (pulled
  taut the same way) replaces the restore-pruned rebuild (``repaired``, ``info["repair"] =
  "grid"``); when the grid finds nothing, the grid at twice the resolution (``"grid-fine"``),
  and last the exact-planner repairs (b, c), whose path is pulled taut too.

The output is deterministic (no randomness, stable sorts).  AGP 3D plans its slices through
the lean entry :func:`solve_slice` (the ``faithful`` construction and statuses, no waypoints,
the exact validity check left to the caller's 3D test).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from functools import cache
from types import ModuleType

import numpy as np

from planners.agp.construct import (
    Construction,
    Line,
    compiled_kernel,
    construct,
    ideal_line,
    order_all,
    prune,
    step_budget,
)
from planners.exact.optimal import plan_optimal
from planners.geometry import (
    CLEARANCE_TOL,
    binding_bounds,
    endpoint_status,
    insert_waypoints,
    point_clearance,
    polyline_length,
    segment_clearances,
)
from planners.jit import AVAILABLE
from planners.registry import PlannerOptions
from planners.separation import load_kernel as load_separation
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
FAITHFUL_NAME = "agp-faithful"

#: [px] sample spacing of the shortcut pass, and its passes (``short`` mode)
SHORTCUT_SPACING = 10.0
SHORTCUT_PASSES = 2
#: sweeps and bisection steps of the corner relaxation after it (``short`` mode)
RELAX_SWEEPS = 3
RELAX_STEPS = 10
#: steps per driving circle of the reverse construction (``short`` mode; the forward one has
#: :func:`planners.agp.construct.step_budget`'s 4): it only offers a second side
REVERSE_BUDGET_PER_CIRCLE = 1
#: cells along the longer side of the workspace for the grid repair (``short`` mode)
GRID_CELLS = 64
#: weight of the grid search's heuristic (weighted A*; the shortcut pass tightens the path)
GRID_WEIGHT = 2.0
#: A* expansions of the grid search per step of its search from E's side, which ends a
#: hopeless search early (:func:`planners.agp.shorten.grid_path`; the same answers): with 1
#: a succeeding search cost up to 1.6× as much on bench scenes, with 8 up to 1.12×, while a
#: Fig. 6A frame's failing 128² search fell from 2.2 to 0.2 (1) and 0.5 ms (8)
GRID_FLOOD_EVERY = 8


class Mode(StrEnum):
    """How AGP 2D builds a leg: ``faithful`` is Algorithm 3 with its repairs, ``short`` the
    default with the documented deviations (module docstring)."""

    FAITHFUL = "faithful"
    SHORT = "short"


def plan_agp(
    problem: Problem,
    *,
    alpha: float = 6.0,
    spacing: float = 10.0,
    until: TerminationCondition | None = None,
    mode: Mode = Mode.SHORT,
) -> Plan:
    """Plan S→(via…)→E with AGP 2D; see the module docstring for statuses and modes.
    ``until`` stops the planner with TIMEOUT once it expires."""
    if problem.dim != 2:
        raise ValueError("plan_agp is the 2D planner; 3D scenes need AGP 3D")
    if alpha <= 0 or spacing <= 0:
        raise ValueError("alpha and spacing must be positive")
    mode = Mode(mode)
    name = NAME if mode is Mode.SHORT else FAITHFUL_NAME
    return plan_through_via(
        problem, name, lambda leg: _plan_leg(leg, alpha, spacing, until, mode, name)
    )


def kept_obstacles(problem: Problem, alpha: float = 6.0) -> np.ndarray:
    """Indices of the obstacles that survive pruning for S→E (for plots), sorted by t."""
    idx, _ = prune(problem.start, problem.goal, problem.centers, problem.radii, alpha)
    return idx


def _plan_leg(
    problem: Problem,
    alpha: float,
    spacing: float,
    stop: TerminationCondition | None,
    mode: Mode,
    name: str,
) -> Plan:
    with stopwatch() as elapsed:
        bad = _endpoint_status(problem)
        if bad is not None:
            return failed_plan(name, problem, bad, elapsed())
        if mode is Mode.SHORT and AVAILABLE:
            nodes, path, status, info = _solve_short(problem, alpha, spacing, stop)
        else:  # without Numba the short mode's passes would cost more than they save
            nodes, path, status, info = _solve(problem, alpha, spacing, stop=stop)
        if nodes is None:
            return failed_plan(name, problem, status, elapsed())
        waypoints = _waypoints(nodes, spacing) if path is None else path
        length = polyline_length(waypoints)
    return Plan(name, status, nodes, waypoints, length, elapsed(), info)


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


def _solve_short(
    problem: Problem, alpha: float, spacing: float, stop: TerminationCondition | None
) -> Solution:
    """The ``short`` mode's leg (module docstring): both directions, shortcut, grid repair."""
    s, e, c, r = problem.start, problem.goal, problem.centers, problem.radii
    line = ideal_line(s, e, c)
    idx, t = prune(s, e, c, r, alpha, line)
    info: dict[str, float | int | str] = {"kept": len(idx)}
    if line is None:
        return np.vstack([s, e]), None, PlanStatus.EXACT, info
    first = construct(s, e, c[idx], r[idx], t, (c, r), problem.bounds, stop=stop, line=line)
    if first.stopped:
        return None, None, PlanStatus.TIMEOUT, info
    second = first  # a failed forward run goes to the grid (the reverse rarely rescues it)
    if first.complete:
        # E→S: the same kept circles (the strip is symmetric) in reverse t-order, t ↦ 1 − t
        back = Line(c - e, s - e, line.dd, 1.0 - line.t, line.order[::-1].copy())
        idx_b, t_b = idx[::-1].copy(), 1.0 - t[::-1]
        steps = REVERSE_BUDGET_PER_CIRCLE * len(idx_b) + 8
        second = construct(e, s, c[idx_b], r[idx_b], t_b, (c, r), problem.bounds, steps, stop, back)
        if second.stopped:
            return None, None, PlanStatus.TIMEOUT, info
    sh = compiled_shorten()
    circ = sh.sorted_circles(
        np.ascontiguousarray(c, dtype=np.float64).reshape(-1, 2),
        np.ascontiguousarray(r, dtype=np.float64),
    )
    rmax = float(r.max(initial=0.0))
    best: FloatArray | None = None
    best_length = np.inf
    for built, direction in ((first, "forward"), (second, "reverse")):
        if built.complete:
            nodes = built.nodes if direction == "forward" else built.nodes[::-1]
            taut = _shortcut(sh, nodes, circ, rmax)
            length = polyline_length(taut)
            if length < best_length:
                best, best_length, info["direction"] = taut, length, direction
    if best is not None:  # each new segment passed the exact test against every zone
        info["repair"] = "none"
        return best, None, PlanStatus.EXACT, info
    if stop is not None and stop.expired():
        return None, None, PlanStatus.TIMEOUT, info
    if proves_infeasible(problem):  # compiled, ~30 µs: before the grid that would fail
        return None, None, PlanStatus.INFEASIBLE, info
    grid = _grid(sh, problem, circ, rmax, GRID_CELLS)
    if grid is not None:
        info["repair"] = "grid"
        return grid, None, PlanStatus.REPAIRED, info
    if stop is not None and stop.expired():
        return None, None, PlanStatus.TIMEOUT, info
    grid = _grid(sh, problem, circ, rmax, 2 * GRID_CELLS)  # a passage between two cells
    if grid is not None:
        info["repair"] = "grid-fine"
        return grid, None, PlanStatus.REPAIRED, info
    if stop is not None and stop.expired():
        return None, None, PlanStatus.TIMEOUT, info
    exact, path, status, info = _repair_with_optimal(problem, first, spacing, info, stop)
    if exact is None or path is None:
        return exact, path, status, info
    return _shortcut(sh, path, circ, rmax), None, status, info


def _shortcut(sh: ModuleType, path: FloatArray, circ: FloatArray, rmax: float) -> FloatArray:
    """:func:`planners.agp.shorten.shortcut` of a valid polyline."""
    if len(path) < 3:
        return np.ascontiguousarray(path, dtype=np.float64)
    taut = np.ascontiguousarray(path, dtype=np.float64)
    taut = sh.shortcut(taut, circ, rmax, SHORTCUT_SPACING, SHORTCUT_PASSES)
    return sh.relax(taut, circ, rmax, RELAX_SWEEPS, RELAX_STEPS)


def _grid(
    sh: ModuleType, problem: Problem, circ: FloatArray, rmax: float, cells: int
) -> FloatArray | None:
    """The grid repair's taut nodes on ``cells`` cells along the longer side, or None when
    the grid finds no path.

    The grid covers the binding workspace, else the box around S, E and every zone with a
    margin of four cells; the search runs in the box's own coordinates (origin at its
    corner).  The result is checked once more with the exact segment test (the translation
    rounds).
    """
    s, e, c, r = problem.start, problem.goal, problem.centers, problem.radii
    box = binding_bounds(problem)
    if box is None:  # room for a few cells around every zone, to pass the outermost ones
        pts = np.vstack([s[None, :], e[None, :], c - r[:, None], c + r[:, None]])
        low, high = pts.min(axis=0), pts.max(axis=0)
        margin = 4.0 * float(np.max(high - low)) / cells + 1.0
        corner = low - margin
        box = high + margin - corner
        local = circ.copy()
        local[0] -= corner[0]
        local[1] -= corner[1]
        (sx, sy), (ex, ey) = (s - corner).tolist(), (e - corner).tolist()
        origin: FloatArray | None = corner
    else:  # the box's corner is the origin: no translation
        origin, local = None, circ
        (sx, sy), (ex, ey) = s.tolist(), e.tolist()
    width, height = float(box[0]), float(box[1])
    found = sh.grid_path(
        local, rmax, sx, sy, ex, ey, width, height, max(width, height) / cells, GRID_WEIGHT,
        GRID_FLOOD_EVERY,
    )  # fmt: skip
    if len(found) == 0:
        return None
    if origin is not None:
        found = found + origin
    found[0], found[-1] = s, e
    if not sh.path_free(found, circ, rmax):
        return None
    return _shortcut(sh, found, circ, rmax)


@cache
def compiled_shorten() -> ModuleType:
    """:mod:`planners.agp.shorten`, imported (compiled, or loaded from Numba's cache) at its
    first use; :class:`AGPPlanner` calls it at construction, as for the kernel."""
    from planners.agp import shorten

    return shorten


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
    mode: Mode = Mode.SHORT

    def __post_init__(self) -> None:
        if AVAILABLE:
            compiled_kernel()
            load_separation()
            if self.mode is Mode.SHORT:
                compiled_shorten()

    @property
    def name(self) -> str:
        return NAME if self.mode is Mode.SHORT else FAITHFUL_NAME

    def plan(self, problem: Problem) -> Plan:
        return plan_agp(problem, alpha=self.alpha, spacing=self.spacing, mode=self.mode)

    def plan_until(self, problem: Problem, deadline: TerminationCondition) -> Plan:
        return plan_agp(
            problem, alpha=self.alpha, spacing=self.spacing, until=deadline, mode=self.mode
        )


def make(options: PlannerOptions) -> AGPPlanner:
    """Registry factory (planners.registry): ``agp``, the ``short`` mode."""
    return AGPPlanner(alpha=options.alpha, spacing=options.spacing)
