"""Exact-optimal reference planner for 2D circles (issue 2, section 3; ``--planner optimal``).

The shortest collision-free S→E path among (possibly overlapping) safety circles is the
shortest path in the tangent visibility graph of :mod:`planners.exact.visibility`, found with
Dijkstra (``scipy.sparse.csgraph``).  Arcs are sampled on a *circumscribed* polygon: its
vertices sit at radius ``r / cos(Δθ/2)`` so that every chord is tangent to the circle and
never enters it.  ``Δθ`` keeps chords ≤ h and ≤ ``MAX_ARC_STEP``; the polygon's outward
bulge is passed to the graph as an arc margin, so a sampled arc cannot clip a neighbouring
zone either: arcs that pass within the bulge (≤ 0.03 px at r = 75 px) of another zone
keep their edge only if their sampled polygon is checked free exactly (so a pinch narrower
than the bulge is treated as closed).

``Plan.length`` is the polyline length of the waypoints; ``info["optimum"]`` is the exact
graph optimum with true arcs [px] (the polyline exceeds it by ≈ r·Δθ²/12 per radian of arc).
The workspace ``bounds`` are enforced when S and E lie inside them (the path stays in the
frame, as AGP's does); otherwise the free space is the unbounded plane.  Deterministic: the
same input gives bit-identical output.

The graph's hot loops (the candidate tangents, their cull and segment test over a grid of the
circles, the arcs and their tests) run compiled with Numba (:mod:`planners.exact.kernel`), with
the results of their numpy references to the bit; building an :class:`OptimalPlanner` (or
:func:`load_kernel`) loads them.

Statuses: ``exact`` (the optimum), ``start_/goal_in_collision``; ``infeasible`` when the first
search bound finds nothing and the separation test (:mod:`planners.separation`) proves that
zones cut S from E (so the graph is not rebuilt at the larger bounds); ``timeout`` when the
caller's :class:`planners.types.TerminationCondition` expires (asked before each bound's
graph build and inside it); ``failed`` when no bound gives a valid path (e.g. a pinch
narrower than the sampled arcs' bulge).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse.csgraph import dijkstra

from planners.exact.visibility import (
    IntArray,
    TangentGraph,
    build_graph,
    compiled_kernel,
    segments_free,
)
from planners.geometry import (
    CLEARANCE_TOL,
    binding_bounds,
    endpoint_status,
    insert_waypoints,
    polyline_length,
    segments_blocked,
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

NAME = "optimal"
#: Largest angular step between arc polygon vertices [rad] (length excess ≈ 2e-4 on arcs).
MAX_ARC_STEP = np.pi / 64
#: Path-length bounds tried, as multiples of the first bound (∞: among all circles).
ELLIPSE_GROWTH = (1.0, 1.35, 1.8, 2.7, np.inf)


def arc_steps(radii: FloatArray, spacing: float) -> FloatArray:
    """Angular step per circle [rad]: chords 2 r tan(Δθ/2) ≤ spacing and Δθ ≤ MAX_ARC_STEP."""
    return np.minimum(2.0 * np.arctan(spacing / (2.0 * radii)), MAX_ARC_STEP)


def _trace(pred: IntArray, goal: int) -> list[int]:
    path = [goal]
    while path[-1] != 0:
        path.append(int(pred[path[-1]]))
    return path[::-1]


def _arc_span(graph: TangentGraph, out_arc: IntArray, x: int, y: int) -> float:
    """Signed span of the lightest arc edge joining nodes x → y [rad] (on a tie, the first
    edge).  Only arcs join two nodes of one circle, and a node starts at most one arc (to its
    ccw neighbour, ``out_arc``), so the edges are ``out_arc[x]`` (x → y) and ``out_arc[y]``."""
    fwd, bwd = int(out_arc[x]), int(out_arc[y])
    edges = [k for k, end in ((fwd, y), (bwd, x)) if k >= 0 and graph.v[k] == end]
    k = min(edges, key=lambda e: (graph.weight[e], e))
    return float(graph.span[k] if k == fwd else -graph.span[k])


def _out_arcs(graph: TangentGraph) -> IntArray:
    """Per node, the index of the arc edge that starts at it (-1: none)."""
    cu = graph.circle[graph.u]
    arcs = np.flatnonzero((cu >= 0) & (cu == graph.circle[graph.v]))
    out = np.full(len(graph.points), -1, dtype=np.int64)
    out[graph.u[arcs]] = arcs
    return out


def _polyline(
    graph: TangentGraph, path: list[int], centers: FloatArray, radii: FloatArray, steps: FloatArray
) -> FloatArray:
    """Path nodes joined by straight tangents and sampled arcs, S first, E last (every arc's
    polygon at once: the vertices of :func:`arc_vertices`, operation by operation)."""
    out_arc = _out_arcs(graph)
    arcs = [
        (k, int(graph.circle[x]), float(graph.angle[x]), _arc_span(graph, out_arc, x, y))
        for k, (x, y) in enumerate(zip(path[:-1], path[1:], strict=True))
        if graph.circle[x] >= 0 and graph.circle[x] == graph.circle[y]
    ]
    nodes = graph.points[path]
    if not arcs:
        return nodes
    hop, circ, theta0, span = (np.array(v) for v in zip(*arcs, strict=True))
    n = np.maximum(1, np.ceil(np.abs(span) / steps[circ] - 1e-9).astype(np.int64))
    n[np.abs(span) < 1e-12] = 0
    d = span / np.maximum(n, 1)
    arc = np.repeat(np.arange(len(n)), n)
    local = np.arange(int(n.sum())) - np.repeat(np.cumsum(n) - n, n)
    theta = theta0[arc] + (local + 0.5) * d[arc]
    rho = radii[circ] / np.cos(0.5 * d)
    verts = centers[circ[arc]] + rho[arc, None] * np.stack([np.cos(theta), np.sin(theta)], axis=1)
    # node k of the path, then the vertices of the arc from node k (if any), in path order
    slot = np.concatenate([np.arange(len(path)) * 1.0, hop[arc] + 0.5])
    return np.vstack([nodes, verts])[np.argsort(slot, kind="stable")]


def _clears(waypoints: FloatArray, problem: Problem) -> bool:
    """:func:`planners.geometry.path_is_valid` with the fast (same-verdict) segment test."""
    ends_ok = np.array_equal(waypoints[0], problem.start) and np.array_equal(
        waypoints[-1], problem.goal
    )
    free = segments_free(waypoints[:-1], waypoints[1:], problem.centers, problem.radii)
    return ends_ok and bool(free.all())


def _straight(problem: Problem, spacing: float, elapsed_ms: float) -> Plan:
    nodes = np.stack([problem.start, problem.goal])
    waypoints = insert_waypoints(nodes, spacing)
    length = polyline_length(waypoints)
    return Plan(NAME, PlanStatus.EXACT, nodes, waypoints, length, elapsed_ms, {"optimum": length})


def _plan_leg(
    problem: Problem, spacing: float, stop: TerminationCondition | None, prove: bool
) -> Plan:
    with stopwatch() as elapsed:
        status = endpoint_status(problem)
        if status is not None:
            return failed_plan(NAME, problem, status, elapsed())
        keep = problem.radii > CLEARANCE_TOL  # smaller zones cannot block anything
        centers, radii = problem.centers[keep], problem.radii[keep]
        s, e = problem.start, problem.goal
        if not segments_blocked(s[None, :], e[None, :], centers, radii)[0]:
            return _straight(problem, spacing, elapsed())
        reach = np.linalg.norm(centers - s, axis=1) + np.linalg.norm(centers - e, axis=1)
        reach -= 2.0 * radii
        base = float(np.linalg.norm(e - s))
        box = binding_bounds(problem)
        best: Candidate | None = None
        # first bound: ‖E − S‖ plus about one detour around the largest circle, (π − 2)·r
        first = 1.1 + 1.2 * float(radii.max()) / base
        for growth in ELLIPSE_GROWTH:
            factor = first * growth
            near = reach <= factor * base  # circles that reach the focal ellipse of this bound
            bound = np.inf if near.all() else factor * base
            if best is None or best.circles != int(near.sum()):
                if best is not None and best.optimum > bound:
                    continue  # fewer circles already need a longer path than this bound
                if best is not None and prove:  # a bound found no path: before a rebuild,
                    prove = False  # rule out (once) that zones cut S from E
                    if proves_infeasible(problem):
                        return failed_plan(NAME, problem, PlanStatus.INFEASIBLE, elapsed())
                found = _shortest(problem, centers[near], radii[near], spacing, box, stop)
                if found is None:
                    return failed_plan(NAME, problem, PlanStatus.TIMEOUT, elapsed())
                best = found
            if best.found is not None and best.optimum <= bound:
                nodes, waypoints, info = best.found
                info["ellipse_factor"] = factor
                length = polyline_length(waypoints)
                return Plan(NAME, PlanStatus.EXACT, nodes, waypoints, length, elapsed(), info)
        return failed_plan(NAME, problem, PlanStatus.FAILED, elapsed())


@dataclass(frozen=True, slots=True)
class Candidate:
    """Graph optimum [px] among ``circles`` of the circles (∞ when there is no path) and,
    when its sampled polyline clears every circle of the problem, (nodes, waypoints, info)."""

    circles: int
    optimum: float
    found: tuple[FloatArray, FloatArray, dict[str, float | int | str]] | None


def _shortest(
    problem: Problem,
    centers: FloatArray,
    radii: FloatArray,
    spacing: float,
    box: FloatArray | None,
    stop: TerminationCondition | None = None,
) -> Candidate | None:
    """Shortest path among a subset of the circles (focal-ellipse pruning, exact), inside
    ``box`` (:func:`planners.geometry.binding_bounds`) when it is given.

    Every S→E path of length ≤ L lies inside the focal ellipse ‖p − S‖ + ‖p − E‖ ≤ L, so
    circles with ‖c − S‖ + ‖c − E‖ − 2r > L cannot touch it: an optimum ≤ L found without
    them is the optimum of the whole scene, and an optimum > L is a lower bound on it.
    None when ``stop`` expires before the search ends.
    """
    if stop is not None and stop.expired():
        return None
    s, e = problem.start, problem.goal
    steps = arc_steps(radii, spacing)
    graph = build_graph(s, e, centers, radii, steps, box, stop)
    if graph is None:
        return None
    dist, pred = dijkstra(graph.matrix(), directed=True, indices=0, return_predecessors=True)
    if stop is not None and stop.expired():
        return None
    optimum = float(dist[1])
    if not np.isfinite(optimum):
        return Candidate(len(radii), optimum, None)
    path = _trace(pred, 1)
    waypoints = insert_waypoints(_polyline(graph, path, centers, radii, steps), spacing)
    if not _clears(waypoints, problem):  # a sampled arc's bulge met a dropped circle
        return Candidate(len(radii), optimum, None)
    info: dict[str, float | int | str] = {
        "optimum": optimum,
        "graph_nodes": len(graph.points),
        "graph_edges": len(graph.u),
    }
    return Candidate(len(radii), optimum, (graph.points[path], waypoints, info))


def load_kernel() -> None:
    """Compile (or load from Numba's cache, ≈ 0.1–0.3 s) the graph's compiled loops
    (:mod:`planners.exact.kernel`) and the compiled separation test
    (:func:`planners.separation.load_kernel`) now, not in a first plan: a frame budget is CPU
    time.  Callers whose plans may reach this planner (AGP's repairs) call it at start-up;
    without Numba it does nothing (the numpy references run)."""
    if AVAILABLE:
        compiled_kernel()
        load_separation()


def plan_optimal(
    problem: Problem,
    *,
    spacing: float = 10.0,
    until: TerminationCondition | None = None,
    prove_infeasible: bool = True,
) -> Plan:
    """Shortest valid path S→(via…)→E with waypoint spacing ≤ ``spacing`` [px]; 2D only.

    ``until`` stops the search (TIMEOUT) at the checkpoints of :func:`_plan_leg` and
    :func:`planners.exact.visibility.build_graph`.  With ``prove_infeasible`` a leg whose
    first search bound finds nothing is given the separation test
    (:mod:`planners.separation`) before the graph is rebuilt: INFEASIBLE when zones cut
    it off.
    """
    if problem.dim != 2:
        raise ValueError("the optimal planner supports 2D scenes only")
    if not spacing > 0:
        raise ValueError("waypoint spacing must be positive")
    return plan_through_via(
        problem, NAME, lambda leg: _plan_leg(leg, spacing, until, prove_infeasible)
    )


@dataclass(slots=True)
class OptimalPlanner:
    """:class:`planners.types.Planner` and :class:`planners.types.BudgetedPlanner` around
    :func:`plan_optimal` (``prove_infeasible`` False: the search alone, for tests).  Building
    one loads the compiled graph loops (:func:`load_kernel`), so that no plan pays for it."""

    spacing: float = 10.0
    prove_infeasible: bool = True
    name: str = NAME

    def __post_init__(self) -> None:
        load_kernel()

    def plan(self, problem: Problem) -> Plan:
        return plan_optimal(problem, spacing=self.spacing, prove_infeasible=self.prove_infeasible)

    def plan_until(self, problem: Problem, deadline: TerminationCondition) -> Plan:
        return plan_optimal(
            problem,
            spacing=self.spacing,
            until=deadline,
            prove_infeasible=self.prove_infeasible,
        )


def make(options: PlannerOptions) -> OptimalPlanner:
    """Registry factory (uses ``options.spacing``)."""
    return OptimalPlanner(spacing=options.spacing)
