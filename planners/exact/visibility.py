"""Tangent visibility graph among circular safety zones (exact 2D shortest paths).

The shortest collision-free path among disjoint or overlapping discs consists of straight
tangent segments and arcs of the zone boundaries.  Nodes are S, E and tangent points on
the circles; edges are

* straight tangents S→circle, E→circle, outer and inner bitangents between circle pairs,
  kept only if they clear every zone (exact segment–circle distance), and
* arcs between angularly consecutive tangent points on one circle, dropped when another
  zone touches the arc (arcs whose sampled polygon could bulge into a neighbour are checked
  on that polygon).

Everything is vectorised in numpy, except the hot loops, which run compiled when Numba is
installed (:mod:`planners.exact.kernel`: the candidate tangents, their cull and segment test
over a grid of the circles, the arcs and their tests; the same results to the bit as the numpy
references kept here, :func:`segments_free_reference`, :func:`_arcs_free_reference` and the
others, which ``build_graph(compiled=False)`` uses).  Blocker pairs come from one sweep per
build (:func:`near_pairs`) instead of all n² pairs per blocker set.  Angles are
polar angles [rad] about a circle's centre in image coordinates (x right, y down), lengths
are [px].
"""

from __future__ import annotations

from dataclasses import dataclass
from types import ModuleType

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import csr_matrix

from planners.geometry import CLEARANCE_TOL
from planners.jit import AVAILABLE
from planners.types import FloatArray, TerminationCondition

IntArray = NDArray[np.int64]
TWO_PI = 2.0 * np.pi
_START, _GOAL = -1, -2  # pseudo circle indices of S and E in candidate segments
_MIN_WEIGHT = 1e-12  # csgraph drops zero-weight entries; coincident nodes stay joined
_CULL_DEPTH = 1e-3  # [px] points deeper than this inside another zone are culled early
_CHUNK_ELEMENTS = 32768  # (segments × circles) entries per block of the numpy segment test
_CHUNK_SEGMENTS = 2048  # segments per block of the compiled segment test (between checkpoints)
_MAX_CELLS = 512  # grid cells per axis, at most
#: blockers (i, j, φ_ij, ψ_ij) of :func:`_blockers`
Blockers = tuple[IntArray, IntArray, FloatArray, FloatArray]


def compiled_kernel() -> ModuleType:
    """:mod:`planners.exact.kernel`, imported (hence compiled, or loaded from Numba's cache)
    at its first use; :class:`planners.exact.optimal.OptimalPlanner` calls it when it is
    built, so that no plan pays for it.  Needs Numba (:data:`planners.jit.AVAILABLE`)."""
    from planners.exact import kernel

    return kernel


@dataclass(frozen=True, slots=True)
class TangentGraph:
    """Nodes (0 = S, 1 = E, then tangent points) and undirected weighted edges.

    ``span`` is the signed arc angle travelled from ``u`` to ``v`` [rad] (ccw positive in
    the atan2 sense), zero for straight edges.
    """

    points: FloatArray  # (M, 2) [px]
    circle: IntArray  # (M,) circle index of each node, -1 for S and E
    angle: FloatArray  # (M,) polar angle of each node on its circle [rad]
    u: IntArray  # (Q,)
    v: IntArray  # (Q,)
    weight: FloatArray  # (Q,) [px]
    span: FloatArray  # (Q,) [rad]

    def matrix(self) -> csr_matrix:
        """Sparse (M, M) adjacency with every edge in both directions (``directed=True``
        then gives the undirected shortest paths without scipy's symmetrisation pass)."""
        m = len(self.points)
        u = np.concatenate([self.u, self.v])
        v = np.concatenate([self.v, self.u])
        w = np.maximum(np.concatenate([self.weight, self.weight]), _MIN_WEIGHT)
        order = np.argsort(u, kind="stable")
        indptr = np.zeros(m + 1, dtype=np.int64)
        np.cumsum(np.bincount(u, minlength=m), out=indptr[1:])
        return csr_matrix((w[order], v[order], indptr), shape=(m, m))


def _unit(theta: FloatArray) -> FloatArray:
    return np.stack([np.cos(theta), np.sin(theta)], axis=-1)


def point_tangent_angles(p: FloatArray, centers: FloatArray, radii: FloatArray) -> FloatArray:
    """Polar angles (N, 2) of the two tangent points from ``p`` on every circle.

    A point on (or, within round-off, inside) a circle gets its radial projection twice.
    """
    rel = p[None, :] - centers
    dist = np.linalg.norm(rel, axis=1)
    phi = np.arctan2(rel[:, 1], rel[:, 0])
    beta = np.arccos(np.clip(radii / np.maximum(dist, 1e-300), -1.0, 1.0))
    return np.stack([phi + beta, phi - beta], axis=1)


def bitangents(
    centers: FloatArray, radii: FloatArray
) -> tuple[IntArray, FloatArray, IntArray, FloatArray]:
    """All outer and inner bitangents as (i, angle on i, j, angle on j), i < j.

    Outer tangents exist when no circle contains the other (d > |r_i - r_j|), inner ones
    when the circles are disjoint (d > r_i + r_j); two of each.
    """
    i, j = np.triu_indices(len(radii), 1)
    rel = centers[j] - centers[i]
    dist = np.linalg.norm(rel, axis=1)
    phi = np.arctan2(rel[:, 1], rel[:, 0])
    safe = np.maximum(dist, 1e-300)
    outer = dist > np.abs(radii[i] - radii[j])
    inner = dist > radii[i] + radii[j]
    b_out = np.arccos(np.clip((radii[i] - radii[j]) / safe, -1.0, 1.0))[outer]
    b_in = np.arccos(np.clip((radii[i] + radii[j]) / safe, -1.0, 1.0))[inner]
    po, pi = phi[outer], phi[inner]
    ai = np.concatenate([po + b_out, po - b_out, pi + b_in, pi - b_in])
    aj = np.concatenate([po + b_out, po - b_out, pi + b_in + np.pi, pi - b_in + np.pi])
    ii = np.concatenate([i[outer], i[outer], i[inner], i[inner]])
    jj = np.concatenate([j[outer], j[outer], j[inner], j[inner]])
    return ii.astype(np.int64), ai, jj.astype(np.int64), aj


def segments_free(a: FloatArray, b: FloatArray, c: FloatArray, r: FloatArray) -> NDArray[np.bool_]:
    """Boolean (K,) — does segment a_k→b_k clear every zone (same rule as segments_blocked)?

    Compiled over a grid of the circles when Numba is installed (:class:`SegmentTest`), else
    :func:`segments_free_reference`; the same verdicts.
    """
    free = SegmentTest(c, r).free_until(a, b, None)
    assert free is not None
    return free


def segments_free_reference(
    a: FloatArray, b: FloatArray, c: FloatArray, r: FloatArray
) -> NDArray[np.bool_]:
    """:func:`segments_free` in numpy (the reference of the compiled test).

    Two (K, N) matrix products give every centre's offset across and along each segment;
    only pairs within r + 1 px of the segment's supporting line *and* of its extent along
    it get the exact segment distance, the others are clear by more than 1 px.  Rows are
    processed in cache-sized chunks.
    """
    free = _reference_free_until(a, b, c, r, None)
    assert free is not None
    return free


class SegmentTest:
    """The exact segment test against one set of circles (centres ``c`` (N, 2), radii ``r``
    [px]): a segment is free when every centre lies at least r − ``CLEARANCE_TOL`` from it.

    With Numba the circles are binned once into a uniform grid (:func:`planners.exact.kernel.grid`;
    cell size about one diameter, at most ``_MAX_CELLS`` per axis) and each segment tests the
    circles of the cells it crosses, stopping at its first blocker; else the numpy reference.
    """

    def __init__(self, c: FloatArray, r: FloatArray, compiled: bool = AVAILABLE) -> None:
        self.c, self.r = np.ascontiguousarray(c, np.float64), np.ascontiguousarray(r, np.float64)
        self.kernel = compiled_kernel() if compiled and len(self.r) else None
        if self.kernel is not None:
            lo = (self.c - self.r[:, None]).min(axis=0) - 2.0 * self.kernel.PAD
            hi = (self.c + self.r[:, None]).max(axis=0) + 2.0 * self.kernel.PAD
            extent = float((hi - lo).max())
            h = max(2.0 * float(self.r.mean()), extent / _MAX_CELLS, 1.0)
            nx, ny = (int(np.ceil(v / h)) + 1 for v in hi - lo)
            self.params = np.array([lo[0], lo[1], h, float(nx), float(ny)])
            self.start, self.items = self.kernel.grid(self.c, self.r, self.params)

    def free_until(
        self, a: FloatArray, b: FloatArray, stop: TerminationCondition | None
    ) -> NDArray[np.bool_] | None:
        """Boolean (K,) free segments a_k→b_k, or None when ``stop`` expires between two
        chunks of segments."""
        if self.kernel is None:
            return _reference_free_until(a, b, self.c, self.r, stop)
        a = np.ascontiguousarray(a, np.float64).reshape(-1, 2)
        b = np.ascontiguousarray(b, np.float64).reshape(-1, 2)
        parts = []
        for k in range(0, len(a), _CHUNK_SEGMENTS):
            if stop is not None and stop.expired():
                return None
            args = (self.c, self.r, CLEARANCE_TOL, self.params, self.start, self.items)
            parts.append(
                self.kernel.segments_free(
                    a[k : k + _CHUNK_SEGMENTS], b[k : k + _CHUNK_SEGMENTS], *args
                )
            )
        return np.concatenate(parts) if parts else np.ones(0, dtype=bool)


def _reference_free_until(
    a: FloatArray, b: FloatArray, c: FloatArray, r: FloatArray, stop: TerminationCondition | None
) -> NDArray[np.bool_] | None:
    """:func:`segments_free_reference`, or None when ``stop`` expires between two chunks."""
    if len(c) == 0 or len(a) == 0:
        return np.ones(len(a), dtype=bool)
    origin = c.mean(axis=0)
    chunk = max(1, _CHUNK_ELEMENTS // len(c))
    parts = []
    for k in range(0, len(a), chunk):
        if stop is not None and stop.expired():
            return None
        parts.append(_chunk_free(a[k : k + chunk], b[k : k + chunk], c, r, origin))
    return np.concatenate(parts)


def _chunk_free(
    a: FloatArray, b: FloatArray, c: FloatArray, r: FloatArray, origin: FloatArray
) -> NDArray[np.bool_]:
    a0, c0 = a - origin, c - origin
    ab = b - a
    length = np.sqrt(ab[:, 0] * ab[:, 0] + ab[:, 1] * ab[:, 1])
    reach = np.multiply.outer(length, r + 1.0)  # |ab|·(r + 1)
    normal = np.stack([-ab[:, 1], ab[:, 0]], axis=1)  # |normal| = |ab|
    line = normal @ c0.T
    line -= (normal[:, 0] * a0[:, 0] + normal[:, 1] * a0[:, 1])[:, None]
    np.abs(line, out=line)
    near = line <= reach  # ≤: zero-length segments too
    # and not beyond either end by more than r + 1: along = ab·(c − a) ∈ [−reach, |ab|² + reach]
    along = ab @ c0.T
    along -= (ab[:, 0] * a0[:, 0] + ab[:, 1] * a0[:, 1])[:, None]
    near &= along >= -reach
    reach += (length * length)[:, None]
    near &= along <= reach
    ka, na = np.nonzero(near)
    hit = _pair_distances(a[ka], b[ka], c[na]) < r[na] - CLEARANCE_TOL
    return np.bincount(ka[hit], minlength=len(a)) == 0


def _pair_distances(a: FloatArray, b: FloatArray, c: FloatArray) -> FloatArray:
    """Exact distance from c_k to segment a_k→b_k, row-wise (K,) [px] (per coordinate, the
    same to the last bit as the (K, 2) form with ``einsum`` and ``linalg.norm``)."""
    abx, aby = b[:, 0] - a[:, 0], b[:, 1] - a[:, 1]
    acx, acy = c[:, 0] - a[:, 0], c[:, 1] - a[:, 1]
    den = abx * abx + aby * aby
    t = (acx * abx + acy * aby) / np.where(den > 0.0, den, 1.0)
    t = np.clip(t, 0.0, 1.0)
    fx = c[:, 0] - (a[:, 0] + t * abx)
    fy = c[:, 1] - (a[:, 1] + t * aby)
    return np.sqrt(fx * fx + fy * fy)


def _endpoint_coords(
    circ: IntArray, ang: FloatArray, s: FloatArray, e: FloatArray, c: FloatArray, r: FloatArray
) -> FloatArray:
    on = circ >= 0
    idx = np.where(on, circ, 0)
    pts = c[idx] + r[idx, None] * _unit(ang)
    pts[circ == _START] = s
    pts[circ == _GOAL] = e
    return pts


def _candidates(
    s: FloatArray, e: FloatArray, c: FloatArray, r: FloatArray, compiled: bool = AVAILABLE
) -> tuple[IntArray, FloatArray, IntArray, FloatArray]:
    """Every candidate straight tangent segment as (circle a, angle a, circle b, angle b)
    (compiled when Numba is installed: :func:`planners.exact.kernel.candidates`)."""
    if compiled:
        f8 = np.float64
        return compiled_kernel().candidates(
            np.ascontiguousarray(s, f8),
            np.ascontiguousarray(e, f8),
            np.ascontiguousarray(c, f8).reshape(-1, 2),
            np.ascontiguousarray(r, f8),
        )
    return _candidates_reference(s, e, c, r)


def _candidates_reference(
    s: FloatArray, e: FloatArray, c: FloatArray, r: FloatArray
) -> tuple[IntArray, FloatArray, IntArray, FloatArray]:
    """:func:`_candidates` in numpy."""
    n = len(r)
    bi, ba, bj, bb = bitangents(c, r)
    st = point_tangent_angles(s, c, r).reshape(-1)
    et = point_tangent_angles(e, c, r).reshape(-1)
    ids = np.repeat(np.arange(n, dtype=np.int64), 2)
    zeros = np.zeros(2 * n)
    ca = np.concatenate([np.full(2 * n, _START), np.full(2 * n, _GOAL), bi])
    ta = np.concatenate([zeros, zeros, ba])
    cb = np.concatenate([ids, ids, bj])
    tb = np.concatenate([st, et, bb])
    return ca.astype(np.int64), ta, cb.astype(np.int64), tb


@dataclass(frozen=True, slots=True)
class Neighbours:
    """Ordered zone pairs (i, j), i ≠ j, with the distance ‖c_j − c_i‖ [px] and direction
    φ_ij of c_j from c_i [rad]: a superset of the pairs of every blocker set of one build."""

    i: IntArray
    j: IntArray
    dist: FloatArray
    phi: FloatArray


def near_pairs(c: FloatArray, r: FloatArray, reach: float) -> Neighbours:
    """The ordered pairs (i, j), i ≠ j, among them every pair with ‖c_j − c_i‖ < r_i + r_j +
    ``reach`` [px] (a sweep along x, then a box test: a superset, each pair in both orders).

    After sorting by x, zone k can only come within reach of the zones that follow it within
    r_k + r_max + reach in x, so only those are looked at.
    """
    n = len(r)
    if n < 2:
        i = j = np.zeros(0, dtype=np.int64)
    else:
        order = np.argsort(c[:, 0], kind="stable")
        xs, ys, rs = c[order, 0], c[order, 1], r[order]
        pad = reach + 1.0  # [px] round-off margin: the pairs are a superset
        end = np.searchsorted(xs, xs + rs + (float(rs.max()) + pad), side="right")
        count = np.maximum(end - np.arange(1, n + 1), 0)
        i = np.repeat(np.arange(n), count)
        j = i + 1 + (np.arange(int(count.sum())) - np.repeat(np.cumsum(count) - count, count))
        near = np.abs(ys[j] - ys[i]) < rs[i] + rs[j] + pad
        lo, hi = order[i[near]].astype(np.int64), order[j[near]].astype(np.int64)
        i, j = np.concatenate([lo, hi]), np.concatenate([hi, lo])
    rel = c[j] - c[i]
    return Neighbours(i, j, np.linalg.norm(rel, axis=1), np.arctan2(rel[:, 1], rel[:, 0]))


def _blockers(r: FloatArray, margin: FloatArray, pairs: Neighbours) -> Blockers:
    """Pairs (i, j) where zone j grown by ``margin[i]`` reaches circle i's boundary, among
    ``pairs`` (:func:`near_pairs` with a reach ≥ max(margin, 0), or any superset).

    Returns (i, j, direction φ_ij of c_j from c_i, half-width ψ_ij of the covered arc).
    """
    i, j, dist = pairs.i, pairs.j, pairs.dist
    grown = r[j] + margin[i]
    hit = (dist < r[i] + grown) & (dist + grown > r[i]) & (grown > 0.0)
    i, j, dist, grown, phi = i[hit], j[hit], dist[hit], grown[hit], pairs.phi[hit]
    ri = r[i]
    cos_psi = (ri**2 + dist**2 - grown**2) / (2.0 * ri * np.maximum(dist, 1e-12))
    psi = np.arccos(np.clip(cos_psi, -1.0, 1.0))
    return i, j, phi, psi


def _arcs(
    circle: IntArray, angle: FloatArray, compiled: bool = AVAILABLE
) -> tuple[IntArray, IntArray, FloatArray]:
    """Arcs (u, v, ccw span) between angularly consecutive nodes on each circle (compiled
    when Numba is installed: :func:`planners.exact.kernel.arcs`)."""
    if compiled:
        return compiled_kernel().arcs(
            np.ascontiguousarray(circle, np.int64), np.ascontiguousarray(angle, np.float64)
        )
    return _arcs_reference(circle, angle)


def _arcs_reference(circle: IntArray, angle: FloatArray) -> tuple[IntArray, IntArray, FloatArray]:
    """:func:`_arcs` in numpy."""
    on = np.flatnonzero(circle >= 0)
    order = on[np.lexsort((angle[on], circle[on]))]
    circ = circle[order]
    nxt = np.roll(order, -1)
    same = np.roll(circ, -1) == circ
    # Wrap the last node of every circle to that circle's first node.
    first = np.ones(len(order), dtype=bool)
    first[1:] = circ[1:] != circ[:-1]
    group_first = order[np.maximum.accumulate(np.where(first, np.arange(len(order)), 0))]
    nxt = np.where(same, nxt, group_first)
    keep = nxt != order
    u, v = order[keep], nxt[keep]
    span = np.mod(angle[v] - angle[u], TWO_PI)
    return u.astype(np.int64), v.astype(np.int64), span


def _arcs_free(
    circle: IntArray,
    start: FloatArray,
    span: FloatArray,
    blockers: Blockers,
    n_circles: int,
    compiled: bool = AVAILABLE,
) -> NDArray[np.bool_]:
    """Boolean mask of arcs (on ``circle`` from ``start`` ccw by ``span``) no blocker covers
    (compiled when Numba is installed: :func:`planners.exact.kernel.arcs_free`)."""
    if not compiled:
        return _arcs_free_reference(circle, start, span, blockers, n_circles)
    return compiled_kernel().arcs_free(
        np.ascontiguousarray(circle, np.int64),
        np.ascontiguousarray(start, np.float64),
        np.ascontiguousarray(span, np.float64),
        *_csr(blockers, n_circles),
    )


def _arcs_free_reference(
    circle: IntArray,
    start: FloatArray,
    span: FloatArray,
    blockers: Blockers,
    n_circles: int,
) -> NDArray[np.bool_]:
    """:func:`_arcs_free` in numpy (every arc against every blocker of its circle)."""
    bi, _, phi, psi = blockers
    order = np.argsort(bi, kind="stable")
    bi, phi, psi = bi[order], phi[order], psi[order]
    count = np.bincount(bi, minlength=n_circles)
    first = np.cumsum(count) - count
    reps = count[circle]
    arc_idx = np.repeat(np.arange(len(circle)), reps)
    blk = np.repeat(first[circle], reps) + (
        np.arange(reps.sum()) - np.repeat(np.cumsum(reps) - reps, reps)
    )
    half = 0.5 * span[arc_idx]
    gap = np.abs(np.mod(phi[blk] - (start[arc_idx] + half) + np.pi, TWO_PI) - np.pi)
    covered = (gap < half + psi[blk]) | (half + psi[blk] >= np.pi)
    return np.bincount(arc_idx[covered], minlength=len(circle)) == 0


def _outside(
    circ: IntArray,
    angle: FloatArray,
    blockers: Blockers,
    n_circles: int,
) -> NDArray[np.bool_]:
    """False for tangent points covered by a blocker of their circle (S/E rows stay True)."""
    on = circ >= 0
    out = np.ones(len(circ), dtype=bool)
    zero = np.zeros(int(on.sum()))
    out[on] = _arcs_free_reference(circ[on], angle[on], zero, blockers, n_circles)
    return out


def build_graph(
    start: FloatArray,
    goal: FloatArray,
    centers: FloatArray,
    radii: FloatArray,
    arc_step: FloatArray,
    bounds: FloatArray | None = None,
    stop: TerminationCondition | None = None,
    compiled: bool = AVAILABLE,
) -> TangentGraph | None:
    """Tangent visibility graph for S→E among circles (``radii`` > 0); None when ``stop``
    expires first (it is asked between the build's phases and between chunks of the segment
    test, so a build overruns a deadline by at most one chunk or phase).

    ``arc_step`` (N,) [rad] is the caller's polygon step per circle (:func:`arc_vertices`).
    An arc is kept when no other zone grown by the polygon's bulge touches it, or else when
    the true arc is free and its sampled polygon is checked free exactly.  With ``bounds``
    (width, height) [px] the graph keeps only tangent points inside [0, w] × [0, h] and arcs
    that stay inside (their sampled polygon may bulge past the border by the arc margin,
    ≤ 0.03 px); straight edges then stay inside by convexity, and shortest paths in a convex
    box never bend at its border, so the graph stays exact.  ``compiled`` False builds it
    with the numpy references only (the same graph: the test of the compiled tests).
    """
    ca, ta, cb, tb = _candidates(start, goal, centers, radii, compiled)
    if stop is not None and stop.expired():
        return None
    margins = arc_margins(radii, arc_step)
    # one sweep finds the zone pairs of all three blocker sets (cull, arc bulge, exact)
    pairs = near_pairs(centers, radii, max(float(margins.max(initial=0.0)), 0.0))
    # Cheap cull: tangent points clearly inside another zone (angular intervals per circle).
    inner = _blockers(radii, np.full(len(radii), -_CULL_DEPTH), pairs)
    test = SegmentTest(centers, radii, compiled)
    straight = _free_tangents((ca, ta, cb, tb), start, goal, inner, bounds, test, stop)
    if straight is None or (stop is not None and stop.expired()):
        return None
    ca, ta, cb, tb, pa, pb = straight
    k = len(ca)
    # Node ids: 0 = S, 1 = E, then endpoint a of segment q is 2 + q and b is 2 + k + q.
    ua = np.where(ca >= 0, 2 + np.arange(k), np.where(ca == _START, 0, 1))
    vb = 2 + k + np.arange(k)
    points = np.vstack([start[None, :], goal[None, :], pa, pb])
    circle = np.concatenate([[-1, -1], np.where(ca >= 0, ca, -1), cb]).astype(np.int64)
    angle = np.mod(np.concatenate([[0.0, 0.0], ta, tb]), TWO_PI)
    fast = test.kernel is not None
    au, av, aspan = _arcs(circle, angle, fast)
    ok = _free_arcs(
        points, circle, angle, (au, av, aspan), centers, radii, arc_step, margins, pairs, test
    )
    if bounds is not None:
        ok &= _arcs_in_box(centers, radii, circle[au], angle[au], aspan, bounds, fast)
    au, av, aspan = au[ok], av[ok], aspan[ok]
    if stop is not None and stop.expired():
        return None
    seg_len = np.linalg.norm(pb - pa, axis=1)
    return TangentGraph(
        points=points,
        circle=circle,
        angle=angle,
        u=np.concatenate([ua, au]).astype(np.int64),
        v=np.concatenate([vb, av]).astype(np.int64),
        weight=np.concatenate([seg_len, radii[circle[au]] * aspan]),
        span=np.concatenate([np.zeros(k), aspan]),
    )


Tangents = tuple[IntArray, FloatArray, IntArray, FloatArray]


def _free_tangents(
    tangents: Tangents,
    start: FloatArray,
    goal: FloatArray,
    inner: Blockers,
    bounds: FloatArray | None,
    test: SegmentTest,
    stop: TerminationCondition | None,
) -> tuple[IntArray, FloatArray, IntArray, FloatArray, FloatArray, FloatArray] | None:
    """The candidate tangents (circle a, angle a, circle b, angle b) whose tangent points lie
    outside the ``inner`` blockers and inside ``bounds`` and whose segments clear every zone,
    with their end points: (ca, ta, cb, tb, pa, pb); None when ``stop`` expires first.

    Compiled (:func:`planners.exact.kernel.tangents_free`, in chunks between checkpoints) when
    ``test`` is, else in numpy; the same survivors, in the same order, with the same points.
    """
    ca, ta, cb, tb = tangents
    c, r = test.c, test.r
    if test.kernel is None:
        n = len(r)
        both = _outside(np.concatenate([ca, cb]), np.concatenate([ta, tb]), inner, n)
        keep = both[: len(ca)] & both[len(ca) :]
        ca, ta, cb, tb = ca[keep], ta[keep], cb[keep], tb[keep]
        pa = _endpoint_coords(ca, ta, start, goal, c, r)
        pb = _endpoint_coords(cb, tb, start, goal, c, r)
        if bounds is not None:
            keep = _in_box(pa, bounds) & _in_box(pb, bounds)
            ca, ta, cb, tb, pa, pb = ca[keep], ta[keep], cb[keep], tb[keep], pa[keep], pb[keep]
        if stop is not None and stop.expired():
            return None
        free = test.free_until(pa, pb, stop)
        if free is None:
            return None
        return ca[free], ta[free], cb[free], tb[free], pa[free], pb[free]
    first, phi, psi = _csr(inner, len(r))
    unit = np.ascontiguousarray(np.stack([np.cos(ta), np.sin(ta), np.cos(tb), np.sin(tb)], axis=1))
    box = [-np.inf, -np.inf, np.inf, np.inf] if bounds is None else [0.0, 0.0, *bounds[:2]]
    ends = np.array([*start[:2], *goal[:2], *box], dtype=np.float64)
    keep_parts, pa_parts, pb_parts = [], [], []
    for k in range(0, len(ca), _CHUNK_SEGMENTS):
        if stop is not None and stop.expired():
            return None
        part = slice(k, k + _CHUNK_SEGMENTS)
        keep, pa, pb = test.kernel.tangents_free(
            ca[part], ta[part], cb[part], tb[part], unit[part], ends, c, r, first, phi, psi,
            CLEARANCE_TOL, test.params, test.start, test.items,
        )  # fmt: skip
        keep_parts.append(keep)
        pa_parts.append(pa[keep])
        pb_parts.append(pb[keep])
    if not keep_parts:
        empty = np.zeros((0, 2))
        return ca, ta, cb, tb, empty, empty
    keep = np.concatenate(keep_parts)
    return ca[keep], ta[keep], cb[keep], tb[keep], np.vstack(pa_parts), np.vstack(pb_parts)


def _csr(blockers: Blockers, n_circles: int) -> tuple[IntArray, FloatArray, FloatArray]:
    """Blockers grouped by circle: ``first`` (n + 1,) offsets into ``phi``, ``psi``."""
    bi, _, phi, psi = blockers
    order = np.argsort(bi, kind="stable")
    first = np.zeros(n_circles + 1, dtype=np.int64)
    np.cumsum(np.bincount(bi, minlength=n_circles), out=first[1:])
    return first, np.ascontiguousarray(phi[order]), np.ascontiguousarray(psi[order])


def _in_box(points: FloatArray, bounds: FloatArray) -> NDArray[np.bool_]:
    """Points inside [0, w] × [0, h] (boundary included)."""
    return np.all((points >= 0.0) & (points <= bounds[None, :2]), axis=1)


def _arcs_in_box(
    centers: FloatArray,
    reach: FloatArray,
    circ: IntArray,
    start: FloatArray,
    span: FloatArray,
    bounds: FloatArray,
    compiled: bool = AVAILABLE,
) -> NDArray[np.bool_]:
    """:func:`_arcs_in_box_reference`, compiled when Numba is installed
    (:func:`planners.exact.kernel.arcs_in_box`)."""
    if not compiled:
        return _arcs_in_box_reference(centers, reach, circ, start, span, bounds)
    f8 = np.float64
    return compiled_kernel().arcs_in_box(
        np.ascontiguousarray(centers, f8),
        np.ascontiguousarray(reach, f8),
        np.ascontiguousarray(circ, np.int64),
        np.ascontiguousarray(start, f8),
        np.ascontiguousarray(span, f8),
        float(bounds[0]),
        float(bounds[1]),
    )


def _arcs_in_box_reference(
    centers: FloatArray,
    reach: FloatArray,
    circ: IntArray,
    start: FloatArray,
    span: FloatArray,
    bounds: FloatArray,
) -> NDArray[np.bool_]:
    """Arcs (ccw from ``start`` by ``span`` on circle ``circ``) whose points at radius
    ``reach`` [px] stay inside the box: only the axis extremes (θ = 0, π/2, π, 3π/2) can
    leave it when both ends lie inside, so each is tested where the arc passes it."""
    c, rho = centers[circ], reach[circ]
    ok = np.ones(len(circ), dtype=bool)
    for k, (axis, sign) in enumerate(((0, 1.0), (1, 1.0), (0, -1.0), (1, -1.0))):
        passes = np.mod(k * np.pi / 2 - start, TWO_PI) <= span
        extreme = c[:, axis] + sign * rho
        ok &= ~passes | ((extreme >= 0.0) & (extreme <= bounds[axis]))
    return ok


def arc_margins(radii: FloatArray, steps: FloatArray) -> FloatArray:
    """Outward bulge r (1/cos(Δθ/2) − 1) of the circumscribed arc polygon [px]."""
    return radii * (1.0 / np.cos(0.5 * steps) - 1.0)


def arc_vertices(
    center: FloatArray, radius: float, theta0: float, span: float, step: float
) -> FloatArray:
    """Interior vertices (n, 2) of the circumscribed polygon of an arc.

    The arc starts at polar angle ``theta0`` and turns by the signed ``span`` [rad]; the
    polygon's edges lie on the tangents at theta0, theta0 + Δθ, …, theta0 + span, so no chord
    enters the circle.  The vertex set does not depend on the direction of travel.
    """
    if abs(span) < 1e-12:
        return np.zeros((0, 2))
    n = max(1, int(np.ceil(abs(span) / step - 1e-9)))
    d = span / n
    theta = theta0 + (np.arange(n) + 0.5) * d
    rho = radius / np.cos(0.5 * d)
    return center[None, :] + rho * np.stack([np.cos(theta), np.sin(theta)], axis=1)


def _free_arcs(
    points: FloatArray,
    circle: IntArray,
    angle: FloatArray,
    arcs: tuple[IntArray, IntArray, FloatArray],
    centers: FloatArray,
    radii: FloatArray,
    steps: FloatArray,
    margins: FloatArray,
    pairs: Neighbours,
    test: SegmentTest,
) -> NDArray[np.bool_]:
    """Mask of usable arcs: clear of zones grown by ``margins`` (the polygons' bulge), or
    exactly free as sampled polygons (``pairs`` from :func:`near_pairs`, ``test`` over the
    same circles)."""
    au, av, span = arcs
    n = len(radii)
    circ, start = circle[au], angle[au]
    fast = test.kernel is not None
    ok = _arcs_free(circ, start, span, _blockers(radii, margins, pairs), n, fast)
    tight = np.flatnonzero(~ok)
    if len(tight) == 0:
        return ok
    exact = _arcs_free(
        circ[tight], start[tight], span[tight], _blockers(radii, 0 * radii, pairs), n, fast
    )
    for k in tight[exact]:  # rare: arcs passing within the bulge of another zone
        c = int(circ[k])
        inner = arc_vertices(centers[c], float(radii[c]), float(start[k]), float(span[k]), steps[c])
        poly = np.vstack([points[au[k] : au[k] + 1], inner, points[av[k] : av[k] + 1]])
        free = test.free_until(poly[:-1], poly[1:], None)
        ok[k] = free is not None and bool(free.all())
    return ok
