"""Vectorised geometry shared by every planner: clearance, validity and resampling.

All functions work in 2D and 3D on float64 arrays [px]; none divides by a slope.

They work on one coordinate at a time: a broadcast whose innermost axis is the coordinate
(length 2 or 3) runs numpy's inner loop on 2–3 elements per call (the (K, 1, 2) − (1, N, 2)
difference took 34 µs against 4 µs for one (K, N) plane at K = 7, N = 60).  Sums of squares
are formed in the order x, y(, z), as ``linalg.norm`` forms them; the dot products of
:func:`segment_distances` run per coordinate in 2D only (``einsum`` sums three terms in
another order), so every result is the same to the last bit as the (K, N, dim) broadcast's.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
from numpy.typing import NDArray

from planners.types import FloatArray, PlanStatus, Problem

#: Absolute tolerance [px] when deciding whether a point lies outside a safety zone.
#: Tangent constructions touch circles exactly; round-off must not flip them to "inside".
CLEARANCE_TOL = 1e-6


def polyline_length(points: FloatArray) -> float:
    """Sum of segment lengths of a (J, dim) polyline [px]."""
    if len(points) < 2:
        return 0.0
    steps = _sum_sq(points[1:, k] - points[:-1, k] for k in range(points.shape[1]))
    return float(np.sqrt(steps, out=steps).sum())


def distances(points: FloatArray, p: FloatArray) -> FloatArray:
    """‖points_k − p‖ for (K, dim) points [px], per coordinate: the same to the last bit as
    ``np.linalg.norm(points - p, axis=1)`` at a fraction of its per-call cost (the navigator
    forms a dozen such norms per frame)."""
    if points.shape[1] != 2:
        return np.sqrt(_sum_sq(points[:, k] - p[k] for k in range(points.shape[1])))
    dx = points[:, 0] - float(p[0])
    dy = points[:, 1] - float(p[1])
    dx *= dx
    dy *= dy
    dx += dy
    return np.sqrt(dx, out=dx)


def point_clearance(points: FloatArray, centers: FloatArray, radii: FloatArray) -> FloatArray:
    """Signed clearance ``min_i ||p - c_i|| - r_i`` for each point (J,) [px]; +inf if N = 0."""
    pts = np.atleast_2d(points)
    if len(centers) == 0:
        return np.full(len(pts), np.inf)
    d = np.sqrt(_sum_sq(centers[None, :, k] - pts[:, k, None] for k in range(pts.shape[1])))
    d -= radii[None, :]
    return d.min(axis=1)


def _sum_sq(parts: Iterable[FloatArray]) -> FloatArray:
    """x² + y² (+ z²) of coordinate arrays, summed in that order (a new array)."""
    it = iter(parts)
    first = next(it)
    out = first * first
    for part in it:
        out += part * part
    return out


def segment_distances(a: FloatArray, b: FloatArray, centers: FloatArray) -> FloatArray:
    """Exact distance from every centre to every segment a_k→b_k, shape (K, N) [px]."""
    if a.shape[1] != 2:
        return _segment_distances_nd(a, b, centers)
    abx, aby = (b[:, 0] - a[:, 0])[:, None], (b[:, 1] - a[:, 1])[:, None]  # (K, 1)
    acx, acy = centers[None, :, 0] - a[:, 0, None], centers[None, :, 1] - a[:, 1, None]
    denom = abx * abx + aby * aby
    safe = np.where(denom > 0.0, denom, 1.0)
    t = (acx * abx + acy * aby) / safe
    t = np.clip(np.where(denom > 0.0, t, 0.0), 0.0, 1.0)
    # c − foot = c − (a + t·ab), formed as the (K, N, dim) version forms it
    fx = centers[None, :, 0] - (a[:, 0, None] + t * abx)
    fy = centers[None, :, 1] - (a[:, 1, None] + t * aby)
    return np.sqrt(_sum_sq((fx, fy)))


def _segment_distances_nd(a: FloatArray, b: FloatArray, centers: FloatArray) -> FloatArray:
    """:func:`segment_distances` as one (K, N, dim) broadcast (3D)."""
    ab = b - a  # (K, dim)
    ac = centers[None, :, :] - a[:, None, :]  # (K, N, dim)
    denom = np.einsum("kd,kd->k", ab, ab)
    safe = np.where(denom > 0.0, denom, 1.0)
    t = np.einsum("knd,kd->kn", ac, ab) / safe[:, None]
    t = np.clip(np.where(denom[:, None] > 0.0, t, 0.0), 0.0, 1.0)
    foot = a[:, None, :] + t[..., None] * ab[:, None, :]
    return np.linalg.norm(centers[None, :, :] - foot, axis=2)


def segment_clearances(points: FloatArray, centers: FloatArray, radii: FloatArray) -> FloatArray:
    """Per-segment signed clearance of a polyline, shape (J-1,) [px]; +inf when N = 0."""
    if len(points) < 2:
        return point_clearance(points, centers, radii)
    if len(centers) == 0:
        return np.full(len(points) - 1, np.inf)
    d = segment_distances(points[:-1], points[1:], centers) - radii[None, :]
    return d.min(axis=1)


def path_clearance(points: FloatArray, centers: FloatArray, radii: FloatArray) -> float:
    """Minimum signed clearance of a whole polyline against all zones [px]."""
    if len(points) == 0:
        return -np.inf
    return float(segment_clearances(points, centers, radii).min())


def segments_blocked(
    a: FloatArray, b: FloatArray, centers: FloatArray, radii: FloatArray
) -> NDArray[np.bool_]:
    """Boolean (K,) — does segment a_k→b_k enter any safety zone (beyond tolerance)?"""
    if len(centers) == 0:
        return np.zeros(len(a), dtype=bool)
    d = segment_distances(a, b, centers)
    return np.any(d < radii[None, :] - CLEARANCE_TOL, axis=1)


def path_is_valid(points: FloatArray, problem: Problem) -> bool:
    """True if the polyline runs S→E and clears every safety zone (exact segment test)."""
    if len(points) < 1:
        return False
    if not (np.allclose(points[0], problem.start) and np.allclose(points[-1], problem.goal)):
        return False
    return path_clearance(points, problem.centers, problem.radii) >= -CLEARANCE_TOL


#: How far a sampled arc's circumscribed polygon may bulge past the workspace border [px].
BOUNDS_TOL = 0.5


def binding_bounds(problem: Problem) -> FloatArray | None:
    """The workspace (w, h[, d]) [px] a path must stay in, or None when it is unbounded.

    The bounds bind only when S and E lie inside them (else the plane is the workspace).
    """
    box = problem.bounds
    if box is None:
        return None
    limits = box.tolist()  # in floats: a hot path's test, cheaper than two small arrays
    for end in (problem.start.tolist(), problem.goal.tolist()):
        if any(v < 0.0 or v > hi for v, hi in zip(end, limits, strict=True)):
            return None
    return box


def stays_in_bounds(points: FloatArray, problem: Problem) -> bool:
    """True if the polyline stays in the binding workspace (± ``BOUNDS_TOL``)."""
    box = binding_bounds(problem)
    if box is None or len(points) == 0:
        return True
    return bool(np.all((points >= -BOUNDS_TOL) & (points <= box[None, :] + BOUNDS_TOL)))


def endpoint_status(problem: Problem) -> PlanStatus | None:
    """START_/GOAL_IN_COLLISION when an endpoint lies strictly inside a zone, else None."""
    ends = np.stack([problem.start, problem.goal])
    clear = point_clearance(ends, problem.centers, problem.radii)
    if clear[0] < -CLEARANCE_TOL:
        return PlanStatus.START_IN_COLLISION
    if clear[1] < -CLEARANCE_TOL:
        return PlanStatus.GOAL_IN_COLLISION
    return None


def insert_waypoints(nodes: FloatArray, spacing: float) -> FloatArray:
    """Densify a polyline so consecutive waypoints are ≤ ``spacing`` apart [px].

    Each segment is split into ``ceil(len / spacing)`` equal pieces; all nodes are kept.
    """
    if spacing <= 0:
        raise ValueError("waypoint spacing must be positive")
    if len(nodes) < 2:
        return nodes.copy()
    seg = np.diff(nodes, axis=0)
    lengths = np.sqrt(_sum_sq(seg[:, k] for k in range(seg.shape[1])))
    pieces = np.maximum(np.ceil(lengths / spacing), 1).astype(np.int64)
    starts = np.repeat(np.arange(len(seg)), pieces)
    offsets = np.arange(pieces.sum()) - np.repeat(np.cumsum(pieces) - pieces, pieces)
    frac = offsets / np.repeat(pieces, pieces)
    out = np.empty((len(frac) + 1, nodes.shape[1]))
    for k in range(nodes.shape[1]):
        out[:-1, k] = nodes[starts, k] + frac * seg[starts, k]
    out[-1] = nodes[-1]
    return out
