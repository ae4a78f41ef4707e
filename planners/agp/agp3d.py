"""Analytic Geometry-based Planner, 3D (paper Algorithm 4 "3D Analytic Geometry Planner").

The space is cut by n planes through S→E, rotated about d̂ by φ_i = 2π(i−1)/n
(e1 = d̂, e2 = q_i, n_i = e1 × e2).  A sphere (C, r) with |δ| = |(C − S)·n_i| ≤ r meets
plane i in the circle P = C − δ n_i, r_int = √(r² − δ²), i.e. (u, v) = ((C−S)·e1,
(C−S)·e2).  Slicing is vectorised over all planes at once; each slice is then solved by
AGP 2D (:func:`planners.agp.agp2d.plan_agp`, S → (0, 0), E → (L, 0)) and the shortest valid
slice is lifted with g(u, v) = S + u e1 + v e2.

Honest validity.  A lifted point p on plane i satisfies ‖p − C‖² = ‖p − P‖² + δ², so the
lifted path clears a sphere iff its slice path clears that sphere's circle, and spheres
that miss the plane cannot be hit.  The paper's span filter (keep circles with 0 ≤ u ≤ L)
drops circles behind S or beyond E that a detour can still enter (e.g. spheres crowding
the start), so every lifted path is validated against *all* spheres with the exact
segment–sphere distance (:mod:`planners.geometry`).  Slice i's *candidate* is

1. the paper's plan (AGP 2D on the span-filtered circles) if it clears every sphere in
   3D — status ``exact`` when AGP 2D was exact, else ``repaired``;
2. otherwise AGP 2D on *every* circle of the plane (no span filter), if that clears every
   sphere — status ``repaired``, ``info["repair"] = "all-circles"``;
3. otherwise none.

The result is the shortest candidate over the n planes (ties → first in visiting order), or
``failed`` when no plane has one; ``start_/goal_in_collision`` are decided in 3D first.

Speed.  Planes are visited in increasing order of an exact lower bound on any valid path in
that plane (tangent–arc–tangent around the worst single blocking circle,
:func:`detour_bounds`); once the bound reaches the best length found, the remaining planes
cannot win and are skipped.  Slices go through the lean AGP 2D entry
:func:`planners.agp.agp2d.solve_slice` (no waypoints; only the winner is densified, spacing ≤ h,
in 3D).  AGP 2D's optimal-planner repairs (≈ 100 ms each) are held back: the first pass over
the planes allows only the plain construction and its restore-pruned rebuild, and only
when no plane yields a candidate does a second pass allow them (``info["optimal_pass"]``).
So a plane that needs that repair cannot win while another plane has a valid path, which
can make the 3D path a little longer than planning every plane in full.

``bounds`` are not enforced in 3D (AGP 2D gets an unbounded slice).  Deterministic: no
randomness, stable ordering.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planners.agp.agp2d import solve_slice
from planners.geometry import (
    CLEARANCE_TOL,
    endpoint_status,
    insert_waypoints,
    polyline_length,
    segment_clearances,
    segment_distances,
)
from planners.registry import PlannerOptions
from planners.sequential import plan_through_via
from planners.types import FloatArray, Plan, PlanStatus, Problem, failed_plan, stopwatch

NAME = "agp3d"
#: [px] spheres farther than r + this from a plane are skipped by its 3D validity test
REACH_MARGIN = 1e-3


@dataclass(frozen=True, slots=True)
class Slices:
    """All n cutting planes and their circles (Algorithm 4, lines 1–15).

    ``e2``/``normal`` are (n, 3); ``u`` is (M,) (the same on every plane); ``v``, ``delta``
    and ``r_int`` are (n, M) [px]; ``hit`` (n, M) marks spheres that meet plane i and
    ``span`` (M,) those whose u lies in [0, L]; ``reach`` (n, M) the spheres within
    r + REACH_MARGIN of plane i (the only ones a path on it can enter).
    """

    e1: FloatArray
    e2: FloatArray
    normal: FloatArray
    phi: FloatArray
    length: float
    u: FloatArray
    v: FloatArray
    r_int: FloatArray
    hit: np.ndarray
    span: np.ndarray
    reach: np.ndarray  # (n, M): |δ| < r + REACH_MARGIN, the spheres plane i can touch


def orthonormal_perp(d_hat: FloatArray) -> FloatArray:
    """A unit vector ⟂ d̂, built from the coordinate axis least aligned with d̂."""
    axis = np.zeros(3)
    axis[int(np.argmin(np.abs(d_hat)))] = 1.0
    q = _cross(d_hat, axis)
    return q / np.linalg.norm(q)


def _cross(a: FloatArray, b: FloatArray) -> FloatArray:
    """a × b for two 3-vectors (np.cross costs ~20 µs of overhead per call)."""
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def slice_spheres(problem: Problem, n_planes: int) -> Slices:
    """Cut every sphere with every plane at once (vectorised Algorithm 4, lines 1–15)."""
    s, d = problem.start, problem.goal - problem.start
    length = float(np.linalg.norm(d))
    e1 = d / length
    q0 = orthonormal_perp(e1)
    w = _cross(e1, q0)  # q0 rotated by +90° about e1 (Rodrigues, with e1 ⟂ q0)
    phi = 2.0 * np.pi * np.arange(n_planes) / n_planes
    e2 = np.cos(phi)[:, None] * q0[None, :] + np.sin(phi)[:, None] * w[None, :]
    # n_i = e1 × e2 = cos φ (e1 × q0) + sin φ (e1 × w) = cos φ w − sin φ q0
    normal = np.cos(phi)[:, None] * w[None, :] - np.sin(phi)[:, None] * q0[None, :]
    rel = problem.centers - s  # (M, 3)
    delta = normal @ rel.T  # (n, M)
    r = problem.radii[None, :]
    r_int = np.sqrt(np.maximum(r**2 - delta**2, 0.0))
    # |δ| ≤ r (Algorithm 4, line 9); point-like circles (r_int ≤ tol) cannot be entered
    # by more than ~r_int²/2r in 3D, so they are left out of the slice.
    hit = (np.abs(delta) <= r) & (r_int > CLEARANCE_TOL)
    u = rel @ e1
    span = (u >= 0.0) & (u <= length)
    reach = np.abs(delta) < r + REACH_MARGIN
    return Slices(e1, e2, normal, phi, length, u, e2 @ rel.T, r_int, hit, span, reach)


def slice_problem(sl: Slices, i: int, *, span_filter: bool) -> Problem:
    """The 2D problem on plane i: S → (0, 0), E → (L, 0), its circles (u, v, r_int)."""
    keep = sl.hit[i] & sl.span if span_filter else sl.hit[i]
    centers = np.stack([sl.u[keep], sl.v[i, keep]], axis=1)
    return Problem(np.zeros(2), np.array([sl.length, 0.0]), centers, sl.r_int[i, keep].copy(), None)


def lift(sl: Slices, i: int, uv: FloatArray, start: FloatArray) -> FloatArray:
    """g(u, v) = S + u e1 + v e2 on plane i, for a (J, 2) array → (J, 3)."""
    return start[None, :] + uv[:, :1] * sl.e1[None, :] + uv[:, 1:2] * sl.e2[i][None, :]


def plan_agp3d(
    problem: Problem, *, n_planes: int = 16, alpha: float = 6.0, spacing: float = 10.0
) -> Plan:
    """Plan S→(via…)→E in 3D with sliced AGP; see the module docstring for statuses."""
    if problem.dim != 3:
        raise ValueError("plan_agp3d needs a 3D problem (centres (N, 3))")
    if n_planes < 1 or alpha <= 0 or spacing <= 0:
        raise ValueError("n_planes, alpha and spacing must be positive")
    return plan_through_via(problem, NAME, lambda leg: _plan_leg(leg, n_planes, alpha, spacing))


def _plan_leg(problem: Problem, n_planes: int, alpha: float, spacing: float) -> Plan:
    with stopwatch() as elapsed:
        bad = endpoint_status(problem)
        if bad is not None:
            return failed_plan(NAME, problem, bad, elapsed())
        if np.array_equal(problem.start, problem.goal):
            pts = np.vstack([problem.start, problem.goal])
            return Plan(NAME, PlanStatus.EXACT, pts, pts.copy(), 0.0, elapsed(), {"plane": -1})
        found = _best_slice(problem, slice_spheres(problem, n_planes), alpha, spacing)
        if found is None:
            return failed_plan(NAME, problem, PlanStatus.FAILED, elapsed())
        nodes, waypoints, status, info = found
        length = float(np.linalg.norm(np.diff(waypoints, axis=0), axis=1).sum())
    return Plan(NAME, status, nodes, waypoints, length, elapsed(), info)


Found = tuple[FloatArray, FloatArray, PlanStatus, dict[str, float | int | str]]


def blocking(problem: Problem) -> np.ndarray:
    """Indices of the spheres that the segment S→E enters (beyond tolerance).

    The segment lies in every plane, and a sphere meets it iff its circle meets it on every
    plane that cuts the sphere, so this set is the same for all planes.
    """
    if len(problem.centers) == 0:
        return np.zeros(0, dtype=np.int64)
    d = segment_distances(problem.start[None, :], problem.goal[None, :], problem.centers)[0]
    return np.flatnonzero(d < problem.radii - CLEARANCE_TOL)


def detour_bounds(sl: Slices, blocked: np.ndarray) -> FloatArray:
    """Lower bound on any valid path length in each plane (n,) [px].

    A path around circles is at least as long as the shortest path around the single
    blocking circle (``blocked``, from :func:`blocking`) that costs most: tangent + arc +
    tangent, the closed form for one convex obstacle.  Any 3D-valid path on plane i (hence
    any candidate) is ≥ this bound.
    """
    ell = sl.length
    if len(blocked) == 0:
        return np.full(len(sl.phi), ell)
    u = np.broadcast_to(sl.u[blocked], (len(sl.phi), len(blocked)))
    v, r = sl.v[:, blocked], sl.r_int[:, blocked]
    ds = np.maximum(np.hypot(u, v), r)
    de = np.maximum(np.hypot(u - ell, v), r)
    cos_g = (-u * (ell - u) + v**2) / np.maximum(ds * de, 1e-300)
    gamma = np.arccos(np.clip(cos_g, -1.0, 1.0))
    tan_s = np.arccos(np.clip(r / np.maximum(ds, 1e-300), 0.0, 1.0))
    tan_e = np.arccos(np.clip(r / np.maximum(de, 1e-300), 0.0, 1.0))
    arc = np.maximum(gamma - tan_s - tan_e, 0.0)
    around = np.sqrt(ds**2 - r**2) + np.sqrt(de**2 - r**2) + r * arc
    bound = np.maximum(around, ell).max(axis=1)
    return np.asarray(bound, dtype=np.float64)


#: A slice's candidate: (2D nodes, 2D path, 2D status, span filter used, 2D path length).
Candidate = tuple[FloatArray, FloatArray, PlanStatus, bool, float]


def _candidate(
    problem: Problem, sl: Slices, i: int, alpha: float, optimal_repair: bool
) -> Candidate | None:
    """Slice i's candidate: the span-filtered plan if it clears every sphere in 3D, else the
    all-circles plan if that does (``bool`` = span filter used), else None.

    Slices use the lean AGP 2D entry :func:`planners.agp.agp2d.solve_slice` (no waypoints; the
    winner is densified once in 3D); its optimal-planner repairs only with ``optimal_repair``.
    """
    for span_filter in (True, False):
        found = solve_slice(
            slice_problem(sl, i, span_filter=span_filter), alpha, optimal_repair=optimal_repair
        )
        if found is not None and _clear(lift(sl, i, found[1], problem.start), problem, sl.reach[i]):
            return found[0], found[1], found[2], span_filter, polyline_length(found[1])
        if span_filter and not sl.hit[i][~sl.span].any():
            return None  # the filter dropped nothing: the all-circles plan is the same
    return None


def _scan(
    problem: Problem, sl: Slices, alpha: float, bounds: FloatArray, optimal_repair: bool
) -> tuple[tuple[int, Candidate] | None, int]:
    """Shortest candidate over the planes in order of their detour bound, skipping planes
    whose bound cannot beat the best length found; also returns how many were planned."""
    best: tuple[int, Candidate] | None = None
    planned = 0
    for i in np.argsort(bounds, kind="stable"):
        if best is not None and bounds[i] >= best[1][4]:
            break
        planned += 1
        found = _candidate(problem, sl, int(i), alpha, optimal_repair)
        if found is not None and (best is None or found[4] < best[1][4]):
            best = (int(i), found)
    return best, planned


def _best_slice(problem: Problem, sl: Slices, alpha: float, spacing: float) -> Found | None:
    """Shortest candidate over the planes (module docstring).

    First pass: AGP 2D without its optimal-planner repairs (cheap); only when no plane
    yields a candidate, a second pass allows them (``info["optimal_pass"] = 1``).
    """
    blocked = blocking(problem)
    if len(blocked) == 0:  # S→E is free: the global optimum, and every slice's AGP result
        line = np.vstack([problem.start, problem.goal])
        info0: dict[str, float | int | str] = {"plane": -1, "repair": "none", "planes_planned": 0}
        return line, insert_waypoints(line, spacing), PlanStatus.EXACT, info0
    bounds = detour_bounds(sl, blocked)
    best, planned = _scan(problem, sl, alpha, bounds, optimal_repair=False)
    second = best is None
    if second:
        best, more = _scan(problem, sl, alpha, bounds, optimal_repair=True)
        planned += more
    if best is None:
        return None
    i, (nodes2d, path2d, status2d, filtered, _) = best
    exact = filtered and status2d is PlanStatus.EXACT
    info: dict[str, float | int | str] = {
        "plane": i,
        "phi": float(sl.phi[i]),
        "repair": "none" if filtered else "all-circles",
        "planes_planned": planned,
        "optimal_pass": int(second),
    }
    nodes = _pin_ends(lift(sl, i, nodes2d, problem.start), problem)
    waypoints = insert_waypoints(_pin_ends(lift(sl, i, path2d, problem.start), problem), spacing)
    return nodes, waypoints, PlanStatus.EXACT if exact else PlanStatus.REPAIRED, info


def _pin_ends(points: FloatArray, problem: Problem) -> FloatArray:
    """Make a lifted path start and end exactly at S and E (lifting leaves ~1e-13 px)."""
    points[0], points[-1] = problem.start, problem.goal
    return points


def _clear(points: FloatArray, problem: Problem, reach: np.ndarray) -> bool:
    """Exact 3D segment–sphere test of a polyline lifted onto plane i against every sphere.

    Spheres outside ``reach`` (|δ| ≥ r + REACH_MARGIN) cannot be entered: every point of the
    plane lies ≥ |δ| from their centre, and lifted points sit within ~1e-12 px of the plane.
    """
    c, r = problem.centers[reach], problem.radii[reach]
    return bool(segment_clearances(points, c, r).min() >= -CLEARANCE_TOL)


@dataclass(frozen=True, slots=True)
class AGP3DPlanner:
    """AGP 3D as a :class:`planners.types.Planner`."""

    n_planes: int = 16
    alpha: float = 6.0
    spacing: float = 10.0
    name: str = NAME

    def plan(self, problem: Problem) -> Plan:
        return plan_agp3d(problem, n_planes=self.n_planes, alpha=self.alpha, spacing=self.spacing)


def make(options: PlannerOptions) -> AGP3DPlanner:
    """Registry factory (planners.registry); ``options.n_planes`` if present, else 16."""
    n_planes = int(getattr(options, "n_planes", 16))
    return AGP3DPlanner(n_planes=n_planes, alpha=options.alpha, spacing=options.spacing)
