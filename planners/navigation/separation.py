"""Exact infeasibility test: does a chain of overlapping zones separate start from goal?

A blocked lumen makes every planner search to exhaustion before it answers ``failed`` (AGP's
repairs end in the exact visibility planner: 0.4–0.8 s of CPU in the vascular phantom).  A
chain of overlapping safety circles that runs from frame edge to frame edge across the
straight segment S→G an *odd* number of times, or a ring of them that S→G crosses an odd
number of times, cuts the frame in two with S and G on different sides: every path from S
to G enters a zone, so no planner can succeed.

Construction (Z₂ cycle test, cf. Alexander duality: a 1-cycle of the union separates S from
G exactly when it has odd intersection number with a path from S to G):

* nodes are the zones plus one node ``OUT`` for the outside of the frame ``bounds`` (paths
  stay in the frame, so the outside is an uncrossable barrier joining every zone that
  reaches past an edge);
* an edge joins two zones that overlap by more than ``tol`` (the segment between their
  centres lies in their union), and a zone to ``OUT`` when it reaches past an edge by more
  than ``tol`` (the segment from its centre to the edge lies in it);
* an edge weighs 1 when its segment crosses S→G, else 0;
* S and G are separated iff some cycle has odd weight, i.e. iff a node and its copy meet in
  the *double cover* (node v, parity a) — (u, a ⊕ w) — one connected-components call.

The answer is exact for circles in a rectangle (complete: every separation has such a
cycle; sound: a reported one is real).  It is only ever *used* to say "infeasible": anything
degenerate (S or G inside a zone or off the frame) returns None and the caller plans as
usual.  Tangent zones (overlap ≤ ``tol``) leave a zero-clearance gap, which the planners'
validity check (clearance ≥ −tol) accepts, so they are not joined.  Cost: a k-d tree query
for the overlapping pairs and one sparse connected-components call per leg, O((N + E) log N).
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from planners.types import FloatArray, Problem

#: overlap [px] two zones (or a zone and the frame edge) need before they count as joined
OVERLAP_TOL = 1e-6

IntArray = np.ndarray


def blocked_leg(problem: Problem, tol: float = OVERLAP_TOL) -> int | None:
    """Index of the first leg (S→w₁, w₁→w₂, …, →G) that zones provably cut off, else None.

    None also when the test does not apply (3D, a point inside a zone or off the frame).
    """
    if problem.dim != 2:
        return None
    points = np.vstack([problem.start[None, :], problem.via, problem.goal[None, :]])
    keep = problem.radii > tol
    centers, radii = problem.centers[keep], problem.radii[keep]
    if not _points_free(points, centers, radii, problem.bounds):
        return None
    u, v, a, b = _edges(centers, radii, problem.bounds, tol)
    if len(u) == 0:
        return None
    n = len(radii) + 1  # the last node is OUT
    for k in range(len(points) - 1):
        odd = _crosses(points[k], points[k + 1], a, b)
        if _odd_cycle(n, u, v, odd):
            return k
    return None


def proves_infeasible(problem: Problem, tol: float = OVERLAP_TOL) -> bool:
    """True when no path can exist (see :func:`blocked_leg`)."""
    return blocked_leg(problem, tol) is not None


def _points_free(
    points: FloatArray, centers: FloatArray, radii: FloatArray, bounds: FloatArray | None
) -> bool:
    """Every point strictly outside every zone and strictly inside the frame."""
    if bounds is not None and not bool(np.all((points > 0.0) & (points < bounds[None, :]))):
        return False
    if len(centers) == 0:
        return True
    d = np.linalg.norm(points[:, None, :] - centers[None, :, :], axis=2)
    return bool(np.all(d > radii[None, :]))


def _edges(
    centers: FloatArray, radii: FloatArray, bounds: FloatArray | None, tol: float
) -> tuple[IntArray, IntArray, FloatArray, FloatArray]:
    """Edges (u, v) and their segments a→b: overlapping pairs, then zones past an edge."""
    n = len(radii)
    if n == 0:
        empty = np.zeros((0, 2))
        return np.zeros(0, int), np.zeros(0, int), empty, empty
    tree = cKDTree(centers)
    pairs = tree.query_pairs(2.0 * float(radii.max()), output_type="ndarray")
    if len(pairs):
        gap = np.linalg.norm(centers[pairs[:, 0]] - centers[pairs[:, 1]], axis=1)
        pairs = pairs[gap < radii[pairs[:, 0]] + radii[pairs[:, 1]] - tol]
    u, v = pairs[:, 0], pairs[:, 1]
    a, b = centers[u], centers[v]
    if bounds is None:
        return u, v, a, b
    out_i, feet = _edge_contacts(centers, radii, bounds, tol)
    return (
        np.concatenate([u, out_i]),
        np.concatenate([v, np.full(len(out_i), n)]),
        np.vstack([a, centers[out_i]]),
        np.vstack([b, feet]),
    )


def _edge_contacts(
    centers: FloatArray, radii: FloatArray, bounds: FloatArray, tol: float
) -> tuple[IntArray, FloatArray]:
    """Zones reaching past the frame edge, each with a point on or beyond that edge whose
    segment from the centre lies in the zone (the nearest edge's foot, or the centre itself
    when it lies outside the frame)."""
    w, h = float(bounds[0]), float(bounds[1])
    x, y = centers[:, 0], centers[:, 1]
    margins = np.stack([x, w - x, y, h - y], axis=1)  # distance to left, right, top, bottom
    side = np.argmin(margins, axis=1)
    reach = margins[np.arange(len(radii)), side]
    hit = np.flatnonzero(reach < radii - tol)
    feet = centers[hit].copy()
    for s, (axis, edge) in enumerate(((0, 0.0), (0, w), (1, 0.0), (1, h))):
        rows = (side[hit] == s) & (reach[hit] > 0.0)  # centre inside: project onto the edge
        feet[rows, axis] = edge
    return hit, feet


def _crosses(s: FloatArray, g: FloatArray, a: FloatArray, b: FloatArray) -> IntArray:
    """1 where segment a→b crosses segment s→g, else 0.

    The line through s, g is perturbed symbolically (a point on it counts as on its negative
    side), which is the same as testing a segment infinitesimally close to s→g: exact for
    parity as long as s and g lie outside every segment's zones (checked by the caller).
    """
    d = g - s
    side_a = d[0] * (a[:, 1] - s[1]) - d[1] * (a[:, 0] - s[0]) > 0.0
    side_b = d[0] * (b[:, 1] - s[1]) - d[1] * (b[:, 0] - s[0]) > 0.0
    e = b - a
    o_s = e[:, 0] * (s[1] - a[:, 1]) - e[:, 1] * (s[0] - a[:, 0])
    o_g = e[:, 0] * (g[1] - a[:, 1]) - e[:, 1] * (g[0] - a[:, 0])
    return ((side_a != side_b) & (o_s * o_g < 0.0)).astype(np.int64)


def _odd_cycle(n: int, u: IntArray, v: IntArray, odd: IntArray) -> bool:
    """Has the graph (n nodes, edges u–v of parity ``odd``) a cycle of odd total parity?"""
    rows = np.concatenate([u, u + n])
    cols = np.concatenate([v + n * odd, v + n * (1 - odd)])
    graph = coo_matrix((np.ones(len(rows), np.int8), (rows, cols)), shape=(2 * n, 2 * n))
    _, labels = connected_components(graph, directed=False)
    return bool(np.any(labels[:n] == labels[n:]))
