"""Refined AGP (``--planner agp-refined``): AGP 2D followed by a cheap, valid shortening.

1. AGP (:mod:`planners.agp.agp2d`) gives a valid path or a failure status (passed through).
2. Line-of-sight shortcuts over its nodes (:func:`planners.exact.taut.shortcut`).
3. Tangent smoothing ("string pulling"): the taut string that keeps every circle on the
   same side as the shortcut path (:func:`planners.exact.taut.taut_path`), and a second taut
   string grown from the straight line S→E that passes each blocking circle on its
   locally shorter side (:func:`planners.exact.taut.greedy_taut_path`); the shorter valid wins.

Each stage is validated against every safety zone by exact segment–circle distance and
against the workspace bounds, and kept only if it is valid and not longer, so the result is
never longer than AGP's path.
Operator waypoints run leg by leg (planners.sequential).  Deterministic.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from planners.agp.agp2d import plan_agp
from planners.exact.taut import greedy_taut_path, shortcut, taut_path
from planners.geometry import (
    CLEARANCE_TOL,
    insert_waypoints,
    polyline_length,
    segment_clearances,
    stays_in_bounds,
)
from planners.registry import PlannerOptions
from planners.sequential import plan_through_via
from planners.types import FloatArray, Plan, Problem, stopwatch

NAME = "agp-refined"
#: Largest angular step of sampled arcs [rad].
MAX_ARC_STEP = np.pi / 64
#: How many of the first circles met get their side flipped in the greedy neighbourhood.
FLIPS = 6


def plan_agp_refined(problem: Problem, *, alpha: float = 6.0, spacing: float = 10.0) -> Plan:
    """AGP, then shortcut and taut-string smoothing; never longer than AGP."""
    return plan_through_via(problem, NAME, lambda leg: _plan_leg(leg, alpha, spacing))


def _valid(points: FloatArray, problem: Problem) -> bool:
    """Clear of every zone and inside the workspace (a taut arc may not leave the frame)."""
    clear = segment_clearances(points, problem.centers, problem.radii)
    return bool(clear.min() >= -CLEARANCE_TOL) and stays_in_bounds(points, problem)


def _plan_leg(problem: Problem, alpha: float, spacing: float) -> Plan:
    with stopwatch() as elapsed:
        base = plan_agp(problem, alpha=alpha, spacing=spacing)
        if not base.ok:
            return replace(base, planner=NAME, elapsed_ms=elapsed())
        c, r = problem.centers, problem.radii
        start = base.nodes if _valid(base.nodes, problem) else base.waypoints
        best_nodes, best_len = start, polyline_length(start)
        short = shortcut(start, c, r)
        if polyline_length(short) <= best_len:
            best_nodes, best_len = short, polyline_length(short)
        step = max(float(min(MAX_ARC_STEP, spacing / max(float(r.max(initial=1.0)), 1.0))), 1e-3)
        for taut in (taut_path(best_nodes, c, r, step), *_greedy_variants(problem, step)):
            if taut is not None and _valid(taut, problem) and polyline_length(taut) < best_len:
                best_nodes, best_len = taut, polyline_length(taut)
        waypoints = insert_waypoints(best_nodes, spacing)
        length = polyline_length(waypoints)
        if length > base.length:  # cannot happen for valid shortenings; guard anyway
            best_nodes, waypoints, length = base.nodes, base.waypoints, base.length
    info = dict(base.info, agp_length=base.length)
    return Plan(NAME, base.status, best_nodes, waypoints, length, elapsed(), info)


def _greedy_variants(problem: Problem, step: float) -> list[FloatArray | None]:
    """The greedy taut string and its one-flip neighbours (first ``FLIPS`` circles met)."""
    s, e, c, r = problem.start, problem.goal, problem.centers, problem.radii
    base, side = greedy_taut_path(s, e, c, r, step)
    out = [base]
    if base is None:
        return out
    met = np.flatnonzero(side != 0)
    d = e - s
    met = met[np.argsort((c[met] - s) @ d, kind="stable")][:FLIPS]
    for i in met:
        out.append(greedy_taut_path(s, e, c, r, step, {int(i): -int(side[i])})[0])
    return out


@dataclass(frozen=True, slots=True)
class AGPRefinedPlanner:
    """Refined AGP as a :class:`planners.types.Planner`."""

    alpha: float = 6.0
    spacing: float = 10.0
    name: str = NAME

    def plan(self, problem: Problem) -> Plan:
        return plan_agp_refined(problem, alpha=self.alpha, spacing=self.spacing)


def make(options: PlannerOptions) -> AGPRefinedPlanner:
    """Registry factory (planners.registry)."""
    return AGPRefinedPlanner(alpha=options.alpha, spacing=options.spacing)
