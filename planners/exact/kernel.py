"""The tangent graph's hot loops compiled with Numba (issue 15: the exact planner's speed).

* :func:`candidates`: the candidate tangent segments of
  :func:`planners.exact.visibility._candidates_reference`, in its order.
* :func:`tangents_free`: their cull (tangent points inside another zone), end points, box test
  and segment test in one pass; :func:`segments_free`, the exact segment–circle test of
  :func:`planners.exact.visibility.segments_free_reference`.  Both run over a uniform grid of
  the circles (:func:`grid`): a segment tests only the circles of the cells it crosses, each
  once, and stops at its first blocker.
* :func:`arcs`, :func:`arcs_free`, :func:`arcs_in_box`: the arcs between consecutive nodes of a
  circle, their angular cover test and their box test, as in the numpy references of
  :mod:`planners.exact.visibility`.

All use the operations of the numpy references in their order (no fast-math, so no fused
multiply-add; ``sqrt``, ``atan2``, ``acos`` from libm, which numpy's ufuncs call on this
machine): the results are the references' bit for bit, which ``tests/planners/exact/test_kernel.py``
checks graph by graph.  Importing this module compiles it (or loads it from Numba's cache):
import it where it is first needed (:func:`planners.exact.visibility.compiled_kernel`).
Lengths [px], angles [rad].

Grid (``params`` = x₀, y₀, cell size h, nx, ny): circle i is listed in every cell that its
box [c − r − PAD, c + r + PAD] meets.  A segment visits, column by column, the cells its
x-interval in the column spans in y (± PAD), so every point of the segment lies in a visited
cell up to round-off far below PAD; a point of the segment inside circle i lies in i's box,
so i is tested.  The grid is thus only a filter: the verdict is the exhaustive one.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from planners.jit import compiled, inlined
from planners.types import FloatArray

IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

#: [px] margin of the grid's boxes and of a segment's cell span (round-off is ≪ 1e-6 px)
PAD = 1.0
X0, Y0, H, NX, NY = range(5)
TWO_PI = 2.0 * math.pi

_F1, _F2, _I1, _B1 = "f8[::1]", "f8[:, ::1]", "i8[::1]", "b1[::1]"


@inlined
def _cell(v: float, lo: float, h: float, n: int) -> int:
    """Index of the cell of coordinate ``v`` on an axis from ``lo`` with ``n`` cells of ``h``,
    clamped to [0, n − 1]."""
    u = (v - lo) / h
    if u < 1.0:
        return 0
    if u >= n:
        return n - 1
    return int(u)


@inlined
def _box_cells(
    c: FloatArray, r: FloatArray, i: int, x0: float, y0: float, h: float, nx: int, ny: int
) -> tuple[int, int, int, int]:
    """The cell span (ix₀, ix₁, iy₀, iy₁) of circle i's box [c − r − PAD, c + r + PAD]."""
    ix0 = _cell(c[i, 0] - r[i] - PAD, x0, h, nx)
    ix1 = _cell(c[i, 0] + r[i] + PAD, x0, h, nx)
    iy0 = _cell(c[i, 1] - r[i] - PAD, y0, h, ny)
    iy1 = _cell(c[i, 1] + r[i] + PAD, y0, h, ny)
    return ix0, ix1, iy0, iy1


@compiled(f"Tuple(({_I1}, {_I1}))({_F2}, {_F1}, {_F1})")
def grid(c: FloatArray, r: FloatArray, params: FloatArray) -> tuple[IntArray, IntArray]:
    """CSR lists (``start`` (nx·ny + 1,), ``items``) of the circles in each cell (row-major,
    cell = iy·nx + ix)."""
    x0, y0, h = params[X0], params[Y0], params[H]
    nx, ny = int(params[NX]), int(params[NY])
    count = np.zeros(nx * ny + 1, dtype=np.int64)
    for i in range(len(r)):
        ix0, ix1, iy0, iy1 = _box_cells(c, r, i, x0, y0, h, nx, ny)
        for iy in range(iy0, iy1 + 1):
            for ix in range(ix0, ix1 + 1):
                count[iy * nx + ix + 1] += 1
    start = np.cumsum(count)
    fill = start[:-1].copy()
    items = np.empty(start[-1], dtype=np.int64)
    for i in range(len(r)):
        ix0, ix1, iy0, iy1 = _box_cells(c, r, i, x0, y0, h, nx, ny)
        for iy in range(iy0, iy1 + 1):
            for ix in range(ix0, ix1 + 1):
                cell = iy * nx + ix
                items[fill[cell]] = i
                fill[cell] += 1
    return start, items


@inlined
def _enters(ax: float, ay: float, bx: float, by: float, cx: float, cy: float, limit: float) -> bool:
    """Distance from c to segment a→b below ``limit``: the operations of
    :func:`planners.exact.visibility._pair_distances`, in its order."""
    abx, aby = bx - ax, by - ay
    acx, acy = cx - ax, cy - ay
    den = abx * abx + aby * aby
    t = (acx * abx + acy * aby) / (den if den > 0.0 else 1.0)
    t = min(max(t, 0.0), 1.0)
    fx = cx - (ax + t * abx)
    fy = cy - (ay + t * aby)
    return math.sqrt(fx * fx + fy * fy) < limit


@inlined
def _clear(
    ax: float,
    ay: float,
    bx: float,
    by: float,
    k: int,
    c: FloatArray,
    r: FloatArray,
    tol: float,
    params: FloatArray,
    start: IntArray,
    items: IntArray,
    seen: IntArray,
) -> bool:
    """Does segment a→b (the ``k``-th of this call: ``seen`` marks the circles it tested)
    keep every circle's centre at least r − ``tol`` away?  See the module docstring."""
    x0, y0, h = params[X0], params[Y0], params[H]
    nx, ny = int(params[NX]), int(params[NY])
    xmin, xmax = min(ax, bx), max(ax, bx)
    ymin, ymax = min(ay, by), max(ay, by)
    if xmax + PAD < x0 or xmin - PAD > x0 + nx * h or ymax + PAD < y0 or ymin - PAD > y0 + ny * h:
        return True
    dx, dy = bx - ax, by - ay
    steep = abs(dx) < h  # at most two columns: the whole y-range in each
    slope = 0.0 if steep else dy / dx
    for ix in range(_cell(xmin - PAD, x0, h, nx), _cell(xmax + PAD, x0, h, nx) + 1):
        if steep:
            lo, hi = ymin, ymax
        else:
            u0 = min(max(xmin, x0 + ix * h), xmax)
            u1 = min(max(xmin, x0 + (ix + 1) * h), xmax)
            v0 = ay + (u0 - ax) * slope
            v1 = ay + (u1 - ax) * slope
            lo, hi = min(v0, v1), max(v0, v1)
        for iy in range(_cell(lo - PAD, y0, h, ny), _cell(hi + PAD, y0, h, ny) + 1):
            cell = iy * nx + ix
            for p in range(start[cell], start[cell + 1]):
                i = items[p]
                if seen[i] == k:
                    continue
                seen[i] = k
                if _enters(ax, ay, bx, by, c[i, 0], c[i, 1], r[i] - tol):
                    return False
    return True


@compiled(f"{_B1}({_F2}, {_F2}, {_F2}, {_F1}, f8, {_F1}, {_I1}, {_I1})")
def segments_free(
    a: FloatArray,
    b: FloatArray,
    c: FloatArray,
    r: FloatArray,
    tol: float,
    params: FloatArray,
    start: IntArray,
    items: IntArray,
) -> BoolArray:
    """(K,) True where segment a_k→b_k keeps every circle's centre at least r − ``tol``
    away (the grid of :func:`grid` over ``c``, ``r``)."""
    seen = np.full(len(r), -1, dtype=np.int64)
    free = np.ones(len(a), dtype=np.bool_)
    for k in range(len(a)):
        free[k] = _clear(
            a[k, 0], a[k, 1], b[k, 0], b[k, 1], k, c, r, tol, params, start, items, seen
        )
    return free


@inlined
def _covered(
    angle: float, half: float, ci: int, first: IntArray, phi: FloatArray, psi: FloatArray
) -> bool:
    """Does a blocker of circle ``ci`` cover the arc of half-span ``half`` that starts at
    ``angle``?  The test of :func:`planners.exact.visibility._arcs_free_reference`."""
    mid = angle + half
    for q in range(first[ci], first[ci + 1]):
        reach = half + psi[q]
        gap = abs((phi[q] - mid + math.pi) % TWO_PI - math.pi)
        if gap < reach or reach >= math.pi:
            return True
    return False


@compiled(
    f"Tuple(({_B1}, {_F2}, {_F2}))({_I1}, {_F1}, {_I1}, {_F1}, {_F2}, {_F1}, {_F2}, {_F1},"
    f" {_I1}, {_F1}, {_F1}, f8, {_F1}, {_I1}, {_I1})"
)
def tangents_free(
    ca: IntArray,
    ta: FloatArray,
    cb: IntArray,
    tb: FloatArray,
    unit: FloatArray,
    ends: FloatArray,
    c: FloatArray,
    r: FloatArray,
    first: IntArray,
    phi: FloatArray,
    psi: FloatArray,
    tol: float,
    params: FloatArray,
    start: IntArray,
    items: IntArray,
) -> tuple[BoolArray, FloatArray, FloatArray]:
    """The straight candidates of :func:`planners.exact.visibility.build_graph` that survive
    its three filters, in its order, with their end points (K, 2) [px]: (1) both tangent
    points outside every cull blocker (``first``/``phi``/``psi``, :func:`arcs_free` with a
    zero span); (2) both points inside the workspace box [0, w] × [0, h]; (3) the segment
    clear of every circle (the grid of :func:`grid`).

    Candidate k runs from circle ``ca[k]`` at polar angle ``ta[k]`` (−1: S, −2: E) to circle
    ``cb[k]`` at ``tb[k]``; ``unit`` (K, 4) holds cos ta, sin ta, cos tb, sin tb; ``ends`` =
    (S_x, S_y, E_x, E_y, x_lo, y_lo, x_hi, y_hi): the box is (0, 0, w, h), or ±∞ when the
    workspace is unbounded.
    """
    k_all = len(ca)
    keep = np.zeros(k_all, dtype=np.bool_)
    pa = np.zeros((k_all, 2))
    pb = np.zeros((k_all, 2))
    seen = np.full(len(r), -1, dtype=np.int64)
    xlo, ylo, xhi, yhi = ends[4], ends[5], ends[6], ends[7]
    for k in range(k_all):
        i, j = ca[k], cb[k]
        if i >= 0 and _covered(ta[k], 0.5 * 0.0, i, first, phi, psi):
            continue
        if _covered(tb[k], 0.5 * 0.0, j, first, phi, psi):
            continue
        if i >= 0:
            ax = c[i, 0] + r[i] * unit[k, 0]
            ay = c[i, 1] + r[i] * unit[k, 1]
        elif i == -1:
            ax, ay = ends[0], ends[1]
        else:
            ax, ay = ends[2], ends[3]
        bx = c[j, 0] + r[j] * unit[k, 2]
        by = c[j, 1] + r[j] * unit[k, 3]
        pa[k, 0], pa[k, 1], pb[k, 0], pb[k, 1] = ax, ay, bx, by
        if not (xlo <= ax <= xhi and ylo <= ay <= yhi and xlo <= bx <= xhi and ylo <= by <= yhi):
            continue
        keep[k] = _clear(ax, ay, bx, by, k, c, r, tol, params, start, items, seen)
    return keep, pa, pb


@compiled(f"{_B1}({_I1}, {_F1}, {_F1}, {_I1}, {_F1}, {_F1})")
def arcs_free(
    circle: IntArray,
    start: FloatArray,
    span: FloatArray,
    first: IntArray,
    phi: FloatArray,
    psi: FloatArray,
) -> BoolArray:
    """(K,) True where no blocker of circle ``circle[k]`` (rows first[c] … first[c + 1] − 1 of
    ``phi``, ``psi``: direction and half-width of the arc it covers) meets the arc from
    ``start[k]`` ccw by ``span[k]``: the test of
    :func:`planners.exact.visibility._arcs_free_reference`, operation by operation."""
    free = np.ones(len(circle), dtype=np.bool_)
    for k in range(len(circle)):
        free[k] = not _covered(start[k], 0.5 * span[k], circle[k], first, phi, psi)
    return free


@compiled(f"Tuple(({_I1}, {_I1}, {_F1}))({_I1}, {_F1})")
def arcs(circle: IntArray, angle: FloatArray) -> tuple[IntArray, IntArray, FloatArray]:
    """Arcs (u, v, ccw span) between angularly consecutive nodes on each circle: the arcs of
    :func:`planners.exact.visibility._arcs_reference`, in its order (nodes sorted by circle,
    then angle, then index; a circle's last node joins its first)."""
    on = np.flatnonzero(circle >= 0)
    by_angle = on[np.argsort(angle[on], kind="mergesort")]
    order = by_angle[np.argsort(circle[by_angle], kind="mergesort")]
    m = len(order)
    u = np.empty(m, dtype=np.int64)
    v = np.empty(m, dtype=np.int64)
    span = np.empty(m)
    q = 0
    head = 0
    for k in range(m):
        if k > 0 and circle[order[k]] != circle[order[k - 1]]:
            head = k
        last = k + 1 == m or circle[order[k + 1]] != circle[order[k]]
        nxt = order[head] if last else order[k + 1]
        if nxt != order[k]:
            u[q], v[q] = order[k], nxt
            span[q] = (angle[nxt] - angle[order[k]]) % TWO_PI
            q += 1
    return u[:q], v[:q], span[:q]


@compiled(f"{_B1}({_F2}, {_F1}, {_I1}, {_F1}, {_F1}, f8, f8)")
def arcs_in_box(
    c: FloatArray,
    reach: FloatArray,
    circ: IntArray,
    start: FloatArray,
    span: FloatArray,
    w: float,
    h: float,
) -> BoolArray:
    """:func:`planners.exact.visibility._arcs_in_box_reference`, operation by operation."""
    ok = np.ones(len(circ), dtype=np.bool_)
    for q in range(len(circ)):
        i = circ[q]
        for k in range(4):
            axis = k % 2
            sign = 1.0 if k < 2 else -1.0
            if (k * math.pi / 2 - start[q]) % TWO_PI <= span[q]:
                extreme = c[i, axis] + sign * reach[i]
                if not (extreme >= 0.0 and extreme <= (w if axis == 0 else h)):
                    ok[q] = False
    return ok


@inlined
def _norm2(x: float, y: float) -> float:
    """``np.linalg.norm`` of one (2,) row: sqrt(x² + y²), in that order."""
    return math.sqrt(x * x + y * y)


@inlined
def _acos_clipped(x: float) -> float:
    """``np.arccos(np.clip(x, −1, 1))``."""
    return math.acos(min(max(x, -1.0), 1.0))


@compiled(f"Tuple(({_I1}, {_F1}, {_I1}, {_F1}))({_F1}, {_F1}, {_F2}, {_F1})")
def candidates(
    s: FloatArray, e: FloatArray, c: FloatArray, r: FloatArray
) -> tuple[IntArray, FloatArray, IntArray, FloatArray]:
    """The candidate tangent segments of :func:`planners.exact.visibility._candidates_reference`
    as (circle a, angle a, circle b, angle b), in its order: S's two tangents to each circle,
    E's, then the outer (+, −) and inner (+, −) bitangents of the pairs i < j (row-major),
    each block in pair order.  The same operations (``atan2``, ``acos`` and ``sqrt`` of libm,
    as numpy's ufuncs call them)."""
    n = len(r)
    n_out = 0
    n_in = 0
    for i in range(n):
        for j in range(i + 1, n):
            d = _norm2(c[j, 0] - c[i, 0], c[j, 1] - c[i, 1])
            n_out += d > abs(r[i] - r[j])
            n_in += d > r[i] + r[j]
    m = 4 * n + 2 * n_out + 2 * n_in
    ca = np.empty(m, dtype=np.int64)
    ta = np.zeros(m)
    cb = np.empty(m, dtype=np.int64)
    tb = np.empty(m)
    for end in range(2):
        px, py = (s[0], s[1]) if end == 0 else (e[0], e[1])
        for k in range(n):
            rx, ry = px - c[k, 0], py - c[k, 1]
            phi = math.atan2(ry, rx)
            beta = _acos_clipped(r[k] / max(_norm2(rx, ry), 1e-300))
            q = 2 * (end * n + k)
            ca[q] = ca[q + 1] = -1 - end
            cb[q] = cb[q + 1] = k
            tb[q], tb[q + 1] = phi + beta, phi - beta
    o1 = 4 * n
    o2, i1 = o1 + n_out, o1 + 2 * n_out
    i2 = i1 + n_in
    for i in range(n):
        for j in range(i + 1, n):
            dx, dy = c[j, 0] - c[i, 0], c[j, 1] - c[i, 1]
            d = _norm2(dx, dy)
            phi = math.atan2(dy, dx)
            safe = max(d, 1e-300)
            if d > abs(r[i] - r[j]):
                b = _acos_clipped((r[i] - r[j]) / safe)
                ca[o1], cb[o1], ta[o1], tb[o1] = i, j, phi + b, phi + b
                ca[o2], cb[o2], ta[o2], tb[o2] = i, j, phi - b, phi - b
                o1 += 1
                o2 += 1
            if d > r[i] + r[j]:
                b = _acos_clipped((r[i] + r[j]) / safe)
                ca[i1], cb[i1], ta[i1], tb[i1] = i, j, phi + b, phi + b + math.pi
                ca[i2], cb[i2], ta[i2], tb[i2] = i, j, phi - b, phi - b + math.pi
                i1 += 1
                i2 += 1
    return ca, ta, cb, tb
