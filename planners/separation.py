"""Exact infeasibility test: does a chain of overlapping zones separate start from goal?

A blocked lumen makes a planner search to exhaustion before it answers ``failed`` (the
exact planner rebuilds its visibility graph at every search bound; on a generated 200-zone
corridor that cost seconds).  A chain of overlapping safety circles that runs from frame edge
to frame edge across the straight segment S→G an *odd* number of times, or a ring of them
that S→G crosses an odd number of times, cuts the frame in two with S and G on different
sides: every path from S to G enters a zone, so no planner can succeed.  AGP 2D and the exact
planner ask this test before their expensive searches and answer INFEASIBLE at once; the
navigator asks it before a fresh plan with any planner.

Construction (Z₂ cycle test, cf. Alexander duality: a 1-cycle of the union separates S from
G exactly when it has odd intersection number with a path from S to G):

* nodes are the zones plus one node ``OUT`` for the outside of the frame ``bounds`` (paths
  stay in the frame, so the outside is an uncrossable barrier joining every zone that
  reaches past an edge);
* an edge joins two zones that overlap (the segment between their centres lies in their
  union), and a zone to ``OUT`` when it reaches past an edge (the segment from its centre to
  the edge lies in it);
* an edge weighs 1 when its segment crosses S→G, else 0;
* S and G are separated iff some cycle has odd weight: a union-find that keeps each node's
  parity to its root finds the first edge closing an odd cycle.

Tolerance.  The planners accept a path whose clearance is ≥ −``CLEARANCE_TOL``
(:mod:`planners.geometry`), i.e. one that grazes a zone by up to that much.  So the test runs
on zones *shrunk* by ``SHRINK`` = ``CLEARANCE_TOL`` plus a round-off margin: a shrunk zone is
entered by no valid path, the walls it builds are walls for every planner, and "infeasible"
is never claimed for a scene in which a planner's validity check accepts a path.  Tangent or
barely overlapping zones (overlap ≤ 2·``SHRINK``) stay unjoined.

The answer is exact for circles in a rectangle, up to that tolerance (complete: every
separation by the shrunk zones has such a cycle; sound: a reported one is real).  It is only
ever *used* to say "infeasible": anything degenerate (S or G inside a shrunk zone or not
strictly inside the frame) returns None and the caller plans as usual.  Cost: a sweep along
x for the overlapping pairs and a union-find over those pairs per leg, compiled with Numba
(:mod:`planners.separation_kernel`, ≈ 10–30 µs at 60 zones) when Numba is installed; the numpy
version, :func:`blocked_leg_reference` (0.1–0.5 ms), is its reference and the fallback.
"""

from __future__ import annotations

from functools import cache
from types import ModuleType

import numpy as np
from numpy.typing import NDArray

from planners.geometry import CLEARANCE_TOL
from planners.jit import AVAILABLE
from planners.types import FloatArray, Problem

#: how far [px] every zone is shrunk for the test: the planners' clearance tolerance plus a
#: margin for round-off in the overlap and crossing tests
SHRINK = CLEARANCE_TOL + 1e-6

IntArray = NDArray[np.int64]


def blocked_leg(problem: Problem) -> int | None:
    """Index of the first leg (S→w₁, w₁→w₂, …, →G) that zones provably cut off, else None.

    None also when the test does not apply (3D, a point inside a zone or off the frame).
    Compiled (:mod:`planners.separation_kernel`) when Numba is installed, with the answers
    of :func:`blocked_leg_reference`.
    """
    if problem.dim != 2:
        return None
    if not AVAILABLE:  # pragma: no cover - numba is a pinned dependency
        return blocked_leg_reference(problem)
    if len(problem.via) == 0:  # one leg (every AGP leg): no vstack of three arrays
        points = np.empty((2, 2))
        points[0], points[1] = problem.start, problem.goal
    else:
        points = np.vstack([problem.start[None, :], problem.via, problem.goal[None, :]])
    bounds = problem.bounds
    w, h = (0.0, 0.0) if bounds is None else (float(bounds[0]), float(bounds[1]))
    leg = int(
        compiled_kernel().blocked(
            np.ascontiguousarray(points, dtype=np.float64),
            np.ascontiguousarray(problem.centers, dtype=np.float64).reshape(-1, 2),
            np.ascontiguousarray(problem.radii, dtype=np.float64),
            w,
            h,
            bounds is not None,
            SHRINK,
        )
    )
    return leg if leg >= 0 else None


@cache
def compiled_kernel() -> ModuleType:
    """:mod:`planners.separation_kernel`, imported (compiled, or loaded from Numba's cache) at
    its first use: :func:`load_kernel`."""
    from planners import separation_kernel

    return separation_kernel


def load_kernel() -> None:
    """Compile (or load from Numba's cache) the compiled test now, not in a first plan: a
    frame budget is CPU time.  The navigator, AGP 2D and the exact planner call it when they
    are built; without Numba it does nothing (the numpy reference runs)."""
    if AVAILABLE:
        compiled_kernel()


def blocked_leg_reference(problem: Problem) -> int | None:
    """:func:`blocked_leg` on numpy (the reference of :mod:`planners.separation_kernel`)."""
    if problem.dim != 2:
        return None
    points = np.vstack([problem.start[None, :], problem.via, problem.goal[None, :]])
    radii = problem.radii - SHRINK
    keep = radii > 0.0
    centers, radii = problem.centers[keep], radii[keep]
    if not _points_free(points, centers, radii, problem.bounds):
        return None
    u, v, a, b = _edges(centers, radii, problem.bounds)
    if len(u) < 2:  # an odd cycle needs two edges (one zone and OUT, twice) or more
        return None
    n = len(radii) + 1  # the last node is OUT
    for k in range(len(points) - 1):
        odd = _crosses(points[k], points[k + 1], a, b)
        if odd.any() and _odd_cycle(n, u, v, odd):
            return k
    return None


def proves_infeasible(problem: Problem) -> bool:
    """True when no path can exist (see :func:`blocked_leg`)."""
    return blocked_leg(problem) is not None


def _points_free(
    points: FloatArray, centers: FloatArray, radii: FloatArray, bounds: FloatArray | None
) -> bool:
    """Every point strictly outside every (shrunk) zone and strictly inside the frame."""
    if bounds is not None and not bool(np.all((points > 0.0) & (points < bounds[None, :2]))):
        return False
    if len(centers) == 0:
        return True
    d = np.linalg.norm(points[:, None, :] - centers[None, :, :], axis=2)
    return bool(np.all(d > radii[None, :]))


def _edges(
    centers: FloatArray, radii: FloatArray, bounds: FloatArray | None
) -> tuple[IntArray, IntArray, FloatArray, FloatArray]:
    """Edges (u, v) and their segments a→b: overlapping pairs, then zones past an edge."""
    n = len(radii)
    if n == 0:
        empty = np.zeros((0, 2))
        return np.zeros(0, np.int64), np.zeros(0, np.int64), empty, empty
    u, v = _overlapping_pairs(centers, radii)
    a, b = centers[u], centers[v]
    if bounds is None:
        return u, v, a, b
    out_i, feet = _edge_contacts(centers, radii, bounds)
    return (
        np.concatenate([u, out_i]),
        np.concatenate([v, np.full(len(out_i), n, dtype=np.int64)]),
        np.vstack([a, centers[out_i]]),
        np.vstack([b, feet]),
    )


def _overlapping_pairs(centers: FloatArray, radii: FloatArray) -> tuple[IntArray, IntArray]:
    """Pairs (i, j) of zones that overlap (‖c_i − c_j‖ < r_i + r_j), each pair once.

    Sweep along x: after sorting by x, zone k can only meet the zones that follow it within
    r_k + r_max in x, so only those candidate pairs get the exact distance test.
    """
    order = np.argsort(centers[:, 0], kind="stable")
    xs, ys, rs = centers[order, 0], centers[order, 1], radii[order]
    end = np.searchsorted(xs, xs + rs + float(rs.max()), side="left")
    count = end - np.arange(1, len(xs) + 1)
    count = np.maximum(count, 0)
    i = np.repeat(np.arange(len(xs)), count)
    j = i + 1 + (np.arange(int(count.sum())) - np.repeat(np.cumsum(count) - count, count))
    reach = rs[i] + rs[j]
    hit = (xs[j] - xs[i]) ** 2 + (ys[j] - ys[i]) ** 2 < reach * reach
    return order[i[hit]].astype(np.int64), order[j[hit]].astype(np.int64)


def _edge_contacts(
    centers: FloatArray, radii: FloatArray, bounds: FloatArray
) -> tuple[IntArray, FloatArray]:
    """Zones reaching past a frame edge, once per edge they reach past, each with a point on
    or beyond that edge whose segment from the centre lies in the zone (the centre's foot on
    the edge line, or the centre itself when it lies beyond that edge).  A zone past two
    edges thus closes a cycle through ``OUT`` by itself."""
    w, h = float(bounds[0]), float(bounds[1])
    x, y = centers[:, 0], centers[:, 1]
    zones, feet = [], []
    for margin, axis, edge in ((x, 0, 0.0), (w - x, 0, w), (y, 1, 0.0), (h - y, 1, h)):
        hit = np.flatnonzero(margin < radii)
        foot = centers[hit].copy()
        foot[margin[hit] > 0.0, axis] = edge  # centre inside: its foot on the edge line
        zones.append(hit)
        feet.append(foot)
    return np.concatenate(zones).astype(np.int64), np.vstack(feet)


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
    """Has the graph (n nodes, edges u–v of parity ``odd``) a cycle of odd total parity?

    Union-find by size with each node's parity relative to its parent: an edge whose ends
    already share a root closes a cycle of parity p(u) ⊕ p(v) ⊕ w.
    """
    parent = list(range(n))
    parity = [0] * n
    size = [1] * n

    def find(x: int) -> tuple[int, int]:
        p = 0
        while parent[x] != x:
            p ^= parity[x]
            x = parent[x]
        return x, p

    for x, y, w in zip(u.tolist(), v.tolist(), odd.tolist(), strict=True):
        rx, px = find(x)
        ry, py = find(y)
        if rx == ry:
            if px ^ py ^ w:
                return True
            continue
        if size[rx] < size[ry]:
            rx, ry = ry, rx
        parent[ry] = rx
        parity[ry] = px ^ py ^ w
        size[rx] += size[ry]
    return False
