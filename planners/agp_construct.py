"""The node construction of AGP 2D (paper Algorithm 1, lines 2–33), vectorised with numpy.

Choices where Algorithm 1 is open (each keeps the path short and valid):

* Ordering is by the projection parameter t along S→E (never by x), so every direction
  works; the perpendicular family is the set of lines ``(x − c_j)·d = 0`` and the foot of
  v on L_j is ``v + (t_j − t_v) d``.  No slope is ever formed.
* ``NextFootIndex``: the first active retained obstacle whose t_j lies strictly ahead of
  the node's own projection t_v; when none is ahead, the line through E (t = 1).
* ``OutsideAll``: a candidate is accepted only if the point *and the segment from v to it*
  clear every safety circle (pruned and removed ones included), and it lies inside the
  workspace bounds.  Pruning therefore only selects the circles that drive the advance.
* ``TwoNearest``: the circles entering the step v→v̂ come first (the tangents must clear
  them; pruned ones included), then the active retained circles not entirely behind v;
  each group by surface distance ``‖c − v‖ − r``.  Tangent intersections with L_j must lie
  forward along the tangent ray; the shortest valid one wins.
* If the two nearest give no valid intersection, the next ``_WIDEN`` near circles are
  tried (widened search); then the next ``_MAX_SKIP`` perpendicular lines and the line through E.
  ``ShorterTangentToLine`` is covered by the same rule (one circle: its shorter valid
  tangent).  Only where Algorithm 1 would ``break`` does the loop backtrack to the previous
  node and take its next-best candidate (budget ``_BUDGET_PER_CIRCLE`` · M steps), so the
  paper's greedy order is kept whenever it succeeds.
* ``CountIntersections ≤ 1``: read as "the segment v→E enters no safety circle" (a
  tangency is allowed, within planners.geometry.CLEARANCE_TOL).
* ``ClosestObstacle`` is measured from the new node by surface distance.
"""

from __future__ import annotations

import math
from bisect import bisect_left, bisect_right
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from planners.geometry import CLEARANCE_TOL
from planners.types import FloatArray

_EPS_T = 1e-12
_MAX_SKIP = 3
_BUDGET_PER_CIRCLE = 4
_WIDEN = 6  # circles tried after the two nearest


@dataclass(frozen=True, slots=True)
class Construction:
    """Nodes V of one AGP run and whether the loop reached E (no ``break``)."""

    nodes: FloatArray
    complete: bool


def prune(
    start: FloatArray, goal: FloatArray, centers: FloatArray, radii: FloatArray, alpha: float
) -> tuple[np.ndarray, FloatArray]:
    """Indices kept by projection (0 ≤ t ≤ 1) and strip (‖c − g‖ ≤ α r), sorted by t.

    Returns (kept indices, their t).  Paper Eqs. 3–4.
    """
    d = goal - start
    dd = float(d @ d)
    if len(centers) == 0 or dd == 0.0:
        return np.zeros(0, dtype=np.int64), np.zeros(0)
    rel = centers - start
    t = rel @ d / dd
    off = rel - t[:, None] * d
    dist2 = np.einsum("nd,nd->n", off, off)
    keep = (t >= 0.0) & (t <= 1.0) & (dist2 <= (alpha * radii) ** 2)
    idx = np.flatnonzero(keep)
    order = np.argsort(t[idx], kind="stable")
    return idx[order], t[idx][order]


def order_all(
    start: FloatArray, goal: FloatArray, centers: FloatArray
) -> tuple[np.ndarray, FloatArray]:
    """Every obstacle sorted by t (no pruning): the 'restore pruned obstacles' repair."""
    d = goal - start
    dd = float(d @ d)
    if len(centers) == 0 or dd == 0.0:
        return np.zeros(0, dtype=np.int64), np.zeros(0)
    t = (centers - start) @ d / dd
    order = np.argsort(t, kind="stable")
    return order, t[order]


class _Circles:
    """All safety circles with the vectorised tests the construction loop needs."""

    def __init__(
        self,
        centers: FloatArray,
        radii: FloatArray,
        bounds: FloatArray | None,
        start: FloatArray,
        d: FloatArray,
    ) -> None:
        self.c = centers
        self.r = radii
        self.cx = np.ascontiguousarray(centers[:, 0])
        self.cy = np.ascontiguousarray(centers[:, 1])
        self.hi = np.full(2, np.inf) if bounds is None else bounds
        self.wx, self.wy = float(self.hi[0]), float(self.hi[1])
        self.r2 = (np.maximum(radii - CLEARANCE_TOL, 0.0)) ** 2
        # scalar mirror sorted by the projection t on S→E, for culled single-segment tests
        dd = float(d @ d)
        self.sx, self.sy = float(start[0]), float(start[1])
        self.dx, self.dy = float(d[0]) / dd, float(d[1]) / dd
        t = (centers - start) @ d / dd
        order = np.argsort(t, kind="stable")
        self.ts: list[float] = t[order].tolist()
        self.xs: list[float] = self.cx[order].tolist()
        self.ys: list[float] = self.cy[order].tolist()
        self.r2s: list[float] = self.r2[order].tolist()
        self.hmax = float(radii.max(initial=0.0)) / math.sqrt(dd)

    def in_box(self, p: FloatArray) -> bool:
        """Is the point p inside the workspace (if bounded)?"""
        x, y = float(p[0]), float(p[1])
        return 0.0 <= x <= self.wx and 0.0 <= y <= self.wy

    def entered(self, a: FloatArray, b: FloatArray) -> np.ndarray:
        """Boolean (N,): does the single segment a→b enter circle i?"""
        ax, ay = float(a[0]), float(a[1])
        abx, aby = float(b[0]) - ax, float(b[1]) - ay
        acx = self.cx - ax
        acy = self.cy - ay
        den = abx * abx + aby * aby
        if den > 0.0:
            t = (acx * abx + acy * aby) * (1.0 / den)
            np.clip(t, 0.0, 1.0, out=t)
            acx -= t * abx
            acy -= t * aby
        d2: np.ndarray = acx * acx + acy * acy
        return d2 < self.r2

    def seg_clear(self, a: FloatArray, b: FloatArray) -> bool:
        """Does the single segment a→b stay outside every circle?

        Scalar loop over the circles whose projection t can reach the segment's t-range,
        nearest to a first, stopping at the first circle entered.
        """
        ax, ay, bx, by = float(a[0]), float(a[1]), float(b[0]), float(b[1])
        ta = (ax - self.sx) * self.dx + (ay - self.sy) * self.dy
        tb = (bx - self.sx) * self.dx + (by - self.sy) * self.dy
        lo, hi = (ta, tb) if ta <= tb else (tb, ta)
        i0 = bisect_left(self.ts, lo - self.hmax)
        i1 = bisect_right(self.ts, hi + self.hmax)
        abx, aby = bx - ax, by - ay
        den = abx * abx + aby * aby
        inv = 1.0 / den if den > 0.0 else 0.0
        xs, ys, r2s = self.xs, self.ys, self.r2s
        for k in range(i0, i1) if ta <= tb else range(i1 - 1, i0 - 1, -1):
            acx, acy = xs[k] - ax, ys[k] - ay
            u = (acx * abx + acy * aby) * inv
            u = 0.0 if u < 0.0 else (1.0 if u > 1.0 else u)
            ox, oy = acx - u * abx, acy - u * aby
            if ox * ox + oy * oy < r2s[k]:
                return False
        return True


@dataclass(slots=True)
class _Frame:
    """One node on the construction stack with its remaining candidate successors."""

    v: FloatArray
    tv: float
    active: np.ndarray
    successors: Iterator[tuple[FloatArray, float]]


@dataclass(frozen=True, slots=True)
class _Scene:
    """Constant data of one construction: ideal line and circle sets."""

    d: FloatArray
    dn: float
    dhat: FloatArray
    centers: FloatArray  # retained circles, sorted by t (they drive the advancement)
    radii: FloatArray
    t: FloatArray
    half: FloatArray  # t-extent r / |d| of each retained circle
    circles: _Circles  # every circle (validity checks)


def construct(
    start: FloatArray,
    goal: FloatArray,
    centers: FloatArray,
    radii: FloatArray,
    t: FloatArray,
    every: tuple[FloatArray, FloatArray],
    bounds: FloatArray | None = None,
) -> Construction:
    """Algorithm 1's while-loop over retained circles (already sorted by t).

    ``centers, radii, t`` are the retained circles that drive the advancement; ``every``
    holds all safety circles, against which candidates and the finishing test are checked.
    Where Algorithm 1 would ``break``, the loop backtracks to the previous node and takes
    its next-best candidate (bounded budget), so a dead end does not end the construction.
    """
    d = goal - start
    dn = math.sqrt(float(d @ d))
    sc = _Scene(
        d, dn, d / dn, centers, radii, t, radii / dn, _Circles(every[0], every[1], bounds, start, d)
    )
    cx, cy = centers[:, 0], centers[:, 1]
    active = np.ones(len(radii), dtype=bool)
    stack = [_Frame(start, 0.0, active, _successors(sc, start, 0.0, active))]
    deepest = [start]
    for _ in range(_BUDGET_PER_CIRCLE * len(radii) + 8):
        top = stack[-1]
        if sc.circles.seg_clear(top.v, goal):
            return Construction(np.vstack([f.v for f in stack] + [goal]), True)
        nxt = next(top.successors, None)
        if nxt is None:
            stack.pop()
            if not stack:
                break
            continue
        v_new, tj = nxt
        act = top.active.copy()
        if act.any():  # ClosestObstacle(V_end, A) leaves A
            gap = np.hypot(cx - v_new[0], cy - v_new[1]) - radii
            act[int(np.argmin(np.where(act, gap, np.inf)))] = False
        stack.append(_Frame(v_new, tj, act, _successors(sc, v_new, tj, act)))
        if len(stack) > len(deepest):
            deepest = [f.v for f in stack]
    return Construction(np.vstack(deepest), False)


def _successors(
    sc: _Scene, v: FloatArray, tv: float, active: np.ndarray
) -> Iterator[tuple[FloatArray, float]]:
    """Candidate next nodes in Algorithm 1's order of preference, lazily.

    On L_j of the next foot: the perpendicular foot v̂, then the valid tangent intersections
    of the two nearest circles (shortest first), then those of the other nearby circles;
    then the same on the following ``_MAX_SKIP`` lines and on the line through E (t = 1).
    "Nearest" ranks first every circle (pruned or removed ones included) that blocks the
    step v→v̂ (the tangents must clear them), then the active circles near v, each group
    by surface distance ‖c − v‖ − r.
    """
    ahead = sc.t[active & (sc.t > tv + _EPS_T)]
    near: tuple[FloatArray, FloatArray] | None = None
    for tj in [float(x) for x in ahead[:_MAX_SKIP]] + [1.0]:
        if tj <= tv + _EPS_T:
            continue
        vhat = v + (tj - tv) * sc.d
        if sc.circles.seg_clear(v, vhat) and sc.circles.in_box(vhat):
            yield vhat, tj
        blocker = sc.circles.entered(v, vhat)
        if near is None:
            near = _near_circles(sc, v, tv, active)
        bc, br = sc.circles.c[blocker], sc.circles.r[blocker]
        border = np.argsort(np.hypot(bc[:, 0] - v[0], bc[:, 1] - v[1]) - br, kind="stable")
        cand_c = np.vstack([bc[border], near[0]])
        cand_r = np.concatenate([br[border], near[1]])
        step = (tj - tv) * sc.dn
        for lo, hi in ((0, 2), (2, 2 + _WIDEN)):
            if lo >= len(cand_r):
                break
            hits = _tangent_hits(v, cand_c[lo:hi], cand_r[lo:hi], step, sc.dhat)
            for h in _valid_by_length(v, hits, sc.circles):
                yield h, tj


def _near_circles(
    sc: _Scene, v: FloatArray, tv: float, active: np.ndarray
) -> tuple[FloatArray, FloatArray]:
    """Active retained circles not entirely behind v, nearest (surface distance) first."""
    near = active & (sc.t + sc.half > tv)
    near_c, near_r = sc.centers[near], sc.radii[near]
    order = np.argsort(np.hypot(near_c[:, 0] - v[0], near_c[:, 1] - v[1]) - near_r, kind="stable")
    return near_c[order], near_r[order]


def _tangent_hits(
    v: FloatArray, centers: FloatArray, radii: FloatArray, step: float, dhat: FloatArray
) -> FloatArray:
    """Forward intersections of the tangents from v to each circle with L_j, (≤2k, 2).

    Tangent directions are u rotated by ±arcsin(r/d) (Eq. 8 as a rotation); the line L_j
    lies ``step`` [px] ahead of v along d̂, so the ray parameter is step / (w·d̂).
    """
    rel = centers - v
    dist = np.sqrt(np.einsum("nd,nd->n", rel, rel))
    ok = dist > radii
    if not ok.any():
        return np.zeros((0, 2))
    rel, dist, rad = rel[ok], dist[ok], radii[ok]
    u = rel / dist[:, None]
    sb = rad / dist
    cb = np.sqrt(np.maximum(0.0, 1.0 - sb * sb))
    w1 = np.column_stack([u[:, 0] * cb - u[:, 1] * sb, u[:, 0] * sb + u[:, 1] * cb])
    w2 = np.column_stack([u[:, 0] * cb + u[:, 1] * sb, -u[:, 0] * sb + u[:, 1] * cb])
    w = np.vstack([w1, w2])
    along = w @ dhat
    fwd = along > 1e-9
    return v + (step / along[fwd])[:, None] * w[fwd]


def _valid_by_length(v: FloatArray, hits: FloatArray, circles: _Circles) -> Iterator[FloatArray]:
    """Candidates whose segment from v clears every circle, shortest first (lazily)."""
    if len(hits) == 0:
        return
    order = np.argsort(np.hypot(hits[:, 0] - v[0], hits[:, 1] - v[1]), kind="stable")
    for k in order:
        h = hits[k]
        if circles.in_box(h) and circles.seg_clear(v, h):
            yield h
