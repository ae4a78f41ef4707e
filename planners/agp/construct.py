"""The node construction of AGP 2D (paper Algorithm 3, lines 2–33).

Choices where Algorithm 3 is open (each keeps the path short and valid):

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
  tangent).  Only where Algorithm 3 would ``break`` does the loop backtrack to the previous
  node and take its next-best candidate (budget ``_BUDGET_PER_CIRCLE`` · M steps), so the
  paper's greedy order is kept whenever it succeeds.  Backtracking skips what is known to
  fail: the parent's other candidates on the line where its child died, and any candidate
  within ``_DEAD_RADIUS`` of a dead end on the same line (tangents to the same circle from
  nearby nodes meet a line at nearly the same point, so DFS would otherwise rediscover
  one dead end from every ancestor).  This only prunes the search; validity is untouched.
* ``CountIntersections ≤ 1``: read as "the segment v→E enters no safety circle" (a
  tangency is allowed, within planners.geometry.CLEARANCE_TOL).
* ``ClosestObstacle`` is measured from the new node by surface distance.

The loop runs compiled (:mod:`planners.agp.kernel`, Numba) when Numba is installed;
:func:`construct_reference` is the pure-Python original, kept as the reference (the tests
compare both to the last bit) and as the fallback.  The dead-end radius test squares with
``x * x`` (it used ``x ** 2``, which libm's ``pow`` rounds differently in ~0.1 % of cases;
the test decides only whether a candidate lies within 4 px of a dead end).
"""

from __future__ import annotations

import math
from bisect import bisect_left, bisect_right
from collections.abc import Iterator
from dataclasses import dataclass, field
from functools import cache
from types import ModuleType

import numpy as np

from planners.agp.scalar import Circles, TangentRays
from planners.geometry import CLEARANCE_TOL
from planners.jit import AVAILABLE
from planners.types import FloatArray, TerminationCondition

_EPS_T = 1e-12
_MAX_SKIP = 3
_BUDGET_PER_CIRCLE = 4
_WIDEN = 6  # circles tried after the two nearest
_DEAD_RADIUS = 4.0  # [px] a candidate this close to a dead end on its line is skipped
#: construction steps between two questions to a termination condition (compiled loop): a
#: step costs a few µs, a return to Python to ask the clock about as much again (with 1, a
#: deadline made AGP's median plan 1.3× slower); 16 steps overrun a deadline by ≲ 0.1 ms
STOP_EVERY = 16


@dataclass(frozen=True, slots=True)
class Construction:
    """Nodes V of one AGP run, whether the loop reached E (no ``break``), and whether a
    termination condition stopped it first (``stopped``: the nodes are then the deepest
    partial chain, never a path)."""

    nodes: FloatArray
    complete: bool
    stopped: bool = False


@dataclass(frozen=True, slots=True)
class Line:
    """The ideal line S→E and every circle's projection parameter on it, computed once per
    leg for pruning and both constructions: t = (c − S)·d / (d·d), ``order`` the stable
    argsort of t.  ``dd`` = d·d > 0."""

    rel: FloatArray  # c − S (N, 2) [px]
    d: FloatArray  # E − S [px]
    dd: float  # [px²]
    t: FloatArray
    order: np.ndarray


def ideal_line(start: FloatArray, goal: FloatArray, centers: FloatArray) -> Line | None:
    """:class:`Line` of S→E, or None when S = E."""
    d = goal - start
    dd = float(d @ d)
    if dd == 0.0:
        return None
    rel = centers - start
    t = rel @ d / dd
    return Line(rel, d, dd, t, np.argsort(t, kind="stable"))


def prune(
    start: FloatArray,
    goal: FloatArray,
    centers: FloatArray,
    radii: FloatArray,
    alpha: float,
    line: Line | None = None,
) -> tuple[np.ndarray, FloatArray]:
    """Indices kept by projection (0 ≤ t ≤ 1) and strip (‖c − g‖ ≤ α r), sorted by t.

    Returns (kept indices, their t).  Paper Eqs. 3–4.  ``line``: :func:`ideal_line`'s, if
    the caller has it.
    """
    line = ideal_line(start, goal, centers) if line is None else line
    if len(centers) == 0 or line is None:
        return np.zeros(0, dtype=np.int64), np.zeros(0)
    t = line.t
    off = line.rel - t[:, None] * line.d
    dist2 = np.einsum("nd,nd->n", off, off)
    keep = (t >= 0.0) & (t <= 1.0) & (dist2 <= (alpha * radii) ** 2)
    idx = line.order[keep[line.order]]  # the kept ones in stable t-order
    return idx, t[idx]


def order_all(
    start: FloatArray, goal: FloatArray, centers: FloatArray, line: Line | None = None
) -> tuple[np.ndarray, FloatArray]:
    """Every obstacle sorted by t (no pruning): the 'restore pruned obstacles' repair."""
    line = ideal_line(start, goal, centers) if line is None else line
    if len(centers) == 0 or line is None:
        return np.zeros(0, dtype=np.int64), np.zeros(0)
    return line.order, line.t[line.order]


@dataclass(slots=True)
class _Frame:
    """One node on the construction stack with its remaining candidate successors."""

    v: tuple[float, float]
    tv: float
    active: list[bool]
    successors: Iterator[tuple[float, float, float]]
    dead: set[float] = field(default_factory=set)


@dataclass(frozen=True, slots=True)
class _Scene:
    """Constant data of one construction: ideal line and circle sets (as Python floats).

    The retained circles (``cl, cyl, rl``, sorted by their projection ``tl``; ``hl`` is the
    t-extent r / |d|) drive the advancement; ``circles`` holds every circle (validity).
    """

    dx: float
    dy: float
    dn: float
    ex: float  # d̂
    ey: float
    sx: float  # S
    sy: float
    rmax: float
    tl: list[float]
    hl: list[float]
    cl: list[float]
    cyl: list[float]
    rl: list[float]
    circles: Circles
    keyed: tuple[list[float], list[float], list[float]]  # every circle, then the retained


def construct(
    start: FloatArray,
    goal: FloatArray,
    centers: FloatArray,
    radii: FloatArray,
    t: FloatArray,
    every: tuple[FloatArray, FloatArray],
    bounds: FloatArray | None = None,
    steps: int | None = None,
    stop: TerminationCondition | None = None,
    line: Line | None = None,
) -> Construction:
    """Algorithm 3's while-loop over retained circles (already sorted by t), compiled
    (:mod:`planners.agp.kernel`) when Numba is installed, else :func:`construct_reference`;
    both give the same nodes to the last bit.

    ``steps`` caps the loop (default :func:`step_budget` of the retained circles); ``stop``
    is asked before the first step and then every ``STOP_EVERY`` steps (advances or
    backtracks), and ends the loop, ``stopped``, once it has expired.  ``line``:
    :func:`ideal_line` of S→E and ``every`` circle, if the caller has it.
    """
    if not AVAILABLE:  # pragma: no cover - numba is a pinned dependency
        return construct_reference(start, goal, centers, radii, t, every, bounds, steps, stop)
    k = compiled_kernel()
    c_all, r_all = _f2(every[0]), _f1(every[1])
    line = ideal_line(start, goal, c_all) if line is None else line
    if line is None:
        raise ValueError("the construction needs S ≠ E")
    dd, t_all, order = line.dd, line.t, line.order
    budget = step_budget(len(radii)) if steps is None else steps
    n, m, depth = len(r_all), len(radii), budget + 2
    scene = np.empty(k.SCENE_SIZE)
    scene[: k.TOL + 1] = (*start[:2], *goal[:2], dd, *_workspace(bounds), CLEARANCE_TOL)
    geo = np.empty((k.GEO_ROWS, n + m))
    inputs = (scene, geo, order, c_all, r_all, t_all, _f2(centers), _f1(radii), _f1(t))
    fi = np.empty((depth, k.FRAME_INTS), dtype=np.int64)
    ff = np.empty((depth, k.FRAME_FLOATS))
    trail = np.empty((depth, k.TRAIL_COLS))
    g = np.zeros(k.COUNTERS, dtype=np.int64)
    state = (fi, ff, trail, np.empty(depth, dtype=np.int64), g, np.empty(m, dtype=np.bool_))
    if stop is None:
        code = k.run(*inputs, *state, budget, budget + 1)
        return Construction(_nodes(k, code, ff, trail, g, start, goal), code == k.COMPLETE)
    code = k.PAUSED
    while code == k.PAUSED:
        if stop.expired():
            return Construction(_nodes(k, code, ff, trail, g, start, goal), False, True)
        code = k.run(*inputs, *state, budget, STOP_EVERY)
    return Construction(_nodes(k, code, ff, trail, g, start, goal), code == k.COMPLETE)


def _nodes(
    k: ModuleType,
    code: int,
    ff: FloatArray,
    trail: FloatArray,
    g: np.ndarray,
    start: FloatArray,
    goal: FloatArray,
) -> FloatArray:
    """The compiled loop's stack and E when ``code`` is COMPLETE, else its deepest chain."""
    if code == k.COMPLETE:
        top = int(g[k.G_DEPTH])
        out = np.empty((top + 1, 2))
        out[:top] = ff[:top, : k.V_Y + 1]
        out[top] = goal[:2]
        return out
    deep = int(g[k.G_NDEEP])
    return trail[:deep, k.DEEP_X : k.DEEP_Y + 1].copy() if deep else start[None, :2].copy()


def _workspace(bounds: FloatArray | None) -> tuple[float, float]:
    return (math.inf, math.inf) if bounds is None else (float(bounds[0]), float(bounds[1]))


@cache
def compiled_kernel() -> ModuleType:
    """:mod:`planners.agp.kernel`, imported (hence compiled, or loaded from Numba's cache) at
    its first use; call it at start-up to keep that cost (≈ 0.3–1 s from the cache) out of
    the first plan.  Needs Numba (:data:`planners.jit.AVAILABLE`)."""
    from planners.agp import kernel

    return kernel


def _f1(a: FloatArray) -> FloatArray:
    return np.ascontiguousarray(a, dtype=np.float64)


def _f2(a: FloatArray) -> FloatArray:
    return np.ascontiguousarray(a, dtype=np.float64).reshape(-1, 2)


def construct_reference(
    start: FloatArray,
    goal: FloatArray,
    centers: FloatArray,
    radii: FloatArray,
    t: FloatArray,
    every: tuple[FloatArray, FloatArray],
    bounds: FloatArray | None = None,
    steps: int | None = None,
    stop: TerminationCondition | None = None,
) -> Construction:
    """Algorithm 3's while-loop over retained circles (already sorted by t).

    ``steps`` caps the loop (default :func:`step_budget` of the retained circles); ``stop``
    is asked before every ``STOP_EVERY``-th step (advances or backtracks), as the compiled
    loop asks it, and ends the loop, ``stopped``, once it has expired.

    ``centers, radii, t`` are the retained circles that drive the advancement; ``every``
    holds all safety circles, against which candidates and the finishing test are checked.
    Where Algorithm 3 would ``break``, the loop backtracks to the previous node and takes
    its next-best candidate (bounded budget), so a dead end does not end the construction.
    The loop runs on Python floats: its sets are a few circles, where numpy's per-call
    overhead dominates.
    """
    d = goal - start
    dn = math.sqrt(float(d @ d))
    dx, dy = float(d[0]), float(d[1])
    circles = Circles(every[0], every[1], bounds, start, d)
    cl, cyl, rl = centers[:, 0].tolist(), centers[:, 1].tolist(), radii.tolist()
    keyed = (circles.cl + cl, circles.cyl + cyl, circles.rl + rl)
    sc = _Scene(
        dx, dy, dn, dx / dn, dy / dn, float(start[0]), float(start[1]),
        float(radii.max(initial=0.0)), t.tolist(), (radii / dn).tolist(),
        cl, cyl, rl, circles, keyed,
    )  # fmt: skip
    gx, gy = float(goal[0]), float(goal[1])
    s = (float(start[0]), float(start[1]))
    active = [True] * len(sc.rl)
    stack = [_Frame(s, 0.0, active, _successors(sc, s, 0.0, active))]
    deepest = [s]
    dead_ends: dict[float, list[tuple[float, float]]] = {}  # line t_j → dead nodes on it
    for step in range(step_budget(len(sc.rl)) if steps is None else steps):
        if stop is not None and step % STOP_EVERY == 0 and stop.expired():
            return Construction(np.array(deepest), False, True)
        top = stack[-1]
        if sc.circles.clear_xy(top.v[0], top.v[1], gx, gy):
            return Construction(np.array([f.v for f in stack] + [(gx, gy)]), True)
        nxt = next((c for c in top.successors if _promising(c, top.dead, dead_ends)), None)
        if nxt is None:
            stack.pop()
            if not stack:
                break
            stack[-1].dead.add(top.tv)
            dead_ends.setdefault(top.tv, []).append(top.v)
            continue
        hx, hy, tj = nxt
        act = _leave_closest(sc, top.active, hx, hy)
        stack.append(_Frame((hx, hy), tj, act, _successors(sc, (hx, hy), tj, act)))
        if len(stack) > len(deepest):
            deepest = [f.v for f in stack]
    return Construction(np.array(deepest), False)


def step_budget(circles: int) -> int:
    """Loop steps (advances and backtracks) allowed for ``circles`` driving circles."""
    return _BUDGET_PER_CIRCLE * circles + 8


def _promising(
    cand: tuple[float, float, float],
    dead_lines: set[float],
    dead_ends: dict[float, list[tuple[float, float]]],
) -> bool:
    """False for a candidate on a line where a sibling died, or next to a known dead end.

    Dead ends are kept per line, so a candidate is compared only with those on its own line.
    """
    x, y, tj = cand
    if tj in dead_lines:
        return False
    r2 = _DEAD_RADIUS**2
    return all((x - dx) * (x - dx) + (y - dy) * (y - dy) > r2 for dx, dy in dead_ends.get(tj, ()))


def _leave_closest(sc: _Scene, active: list[bool], x: float, y: float) -> list[bool]:
    """ClosestObstacle(V_end, A) leaves A: the active circle of least surface distance
    from (x, y) (first on ties), on a copy of the mask."""
    act = list(active)
    closest = _nearest(sc, x, y, act, -math.inf, 1)
    if closest:
        act[closest[0]] = False
    return act


def _nearest(
    sc: _Scene, x: float, y: float, active: list[bool], t_min: float, count: int
) -> list[int]:
    """The ``count`` active retained circles with t + half > t_min nearest to (x, y).

    Ranked by (surface distance ‖c − p‖ − r, index), i.e. a stable argsort.  The search
    walks outwards from p's projection t_p along the t-sorted circles and stops once the
    projection bound |t − t_p|·|d| − r_max ≤ ‖c − p‖ − r exceeds the count-th best.
    """
    tl, hl, cl, cyl, rl, dn = sc.tl, sc.hl, sc.cl, sc.cyl, sc.rl, sc.dn
    tp = ((x - sc.sx) * sc.dx + (y - sc.sy) * sc.dy) / (dn * dn)
    slack = sc.rmax + 1e-9 * (1.0 + dn)
    best: list[tuple[float, int]] = []
    worst, m = math.inf, len(tl)  # worst = count-th best gap once ``best`` is full
    lo = bisect_left(tl, tp) - 1
    hi = lo + 1
    while lo >= 0 or hi < m:
        b_lo = (tp - tl[lo]) * dn - slack if lo >= 0 else math.inf
        b_hi = (tl[hi] - tp) * dn - slack if hi < m else math.inf
        if b_lo <= b_hi:
            if b_lo > worst:
                break
            k, lo = lo, lo - 1
        else:
            if b_hi > worst:
                break
            k, hi = hi, hi + 1
        if active[k] and tl[k] + hl[k] > t_min:
            item = (math.hypot(cl[k] - x, cyl[k] - y) - rl[k], k)
            if len(best) < count or item < best[-1]:
                best.append(item)
                best.sort()
                if len(best) >= count:
                    del best[count:]
                    worst = best[-1][0]
    return [k for _, k in best]


def _successors(
    sc: _Scene, v: tuple[float, float], tv: float, active: list[bool]
) -> Iterator[tuple[float, float, float]]:
    """Candidate next nodes (x, y, t_j) in Algorithm 3's order of preference, lazily.

    On L_j of the next foot: the perpendicular foot v̂, then the valid tangent intersections
    of the two nearest circles (shortest first), then those of the other nearby circles;
    then the same on the following ``_MAX_SKIP`` lines and on the line through E (t = 1).
    "Nearest" ranks first every circle (pruned or removed ones included) that blocks the
    step v→v̂ (the tangents must clear them), then the active circles near v, each group
    by surface distance ‖c − v‖ − r.  The tangent directions from v are computed once per
    node (they do not depend on L_j).
    """
    tl = sc.tl
    ahead = [tl[k] for k in range(bisect_right(tl, tv + _EPS_T), len(tl)) if active[k]]
    circles = sc.circles
    vx, vy = v
    near: list[int] | None = None
    rays = TangentRays(vx, vy, sc.ex, sc.ey, sc.keyed)
    # circles found blocking steps from v, tested first next time (per tangent ray: a
    # longer step along the same ray is likely blocked by the same circle)
    last, seen = -1, dict[int, int]()
    for tj in ahead[:_MAX_SKIP] + [1.0]:
        if tj <= tv + _EPS_T:
            continue
        hx, hy = vx + (tj - tv) * sc.dx, vy + (tj - tv) * sc.dy
        if circles.clear_xy(vx, vy, hx, hy) and circles.in_xy(hx, hy):
            yield hx, hy, tj
        if near is None:
            near = [len(circles.rl) + k for k in _nearest(sc, vx, vy, active, tv, 2 + _WIDEN)]
        cand = [k for _, k in circles.entered(vx, vy, hx, hy)] + near
        step = (tj - tv) * sc.dn
        for lo, hi in ((0, 2), (2, 2 + _WIDEN)):
            if lo >= len(cand):
                break
            for _, ray, px, py in rays.hits(cand[lo:hi], step):
                if not circles.in_xy(px, py):
                    continue
                hit = circles.blocker(vx, vy, px, py, seen.get(ray, last))
                if hit < 0:
                    yield px, py, tj
                else:
                    seen[ray] = last = hit
