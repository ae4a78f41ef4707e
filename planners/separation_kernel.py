"""The separation test of :mod:`planners.separation` compiled with Numba (issue 15: the tails).

:func:`blocked` is :func:`planners.separation.blocked_leg_reference` in one compiled pass: the
shrunk zones, the test of the tour's points, the sweep along x for the overlapping pairs, the
zones past a frame edge, the crossing parities and the parity union-find.  The numpy reference
made some 40 small array operations and a Python loop per call (0.1–0.5 ms at 55–60 zones, the
fixed cost of every fresh plan in the navigator and of AGP's hard scenes); this is one call.

The arithmetic is the reference's, operation by operation and in its order (no fast-math; the
pairs in the stable x-order, each edge's segment in the reference's direction, ``sqrt`` of
``dx·dx + dy·dy`` for the points' distances), so every edge and every crossing parity is the
reference's to the bit.  The union-find visits the edges in another order, which cannot change
its answer: the edges close an odd cycle or they do not.  ``tests/planners/test_separation.py``
compares both on random scenes.  Importing this module compiles it (or loads it from Numba's
cache): import it where it is first needed (:func:`planners.separation.load_kernel`).
Lengths [px].
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from planners.jit import compiled, inlined
from planners.types import FloatArray

IntArray = NDArray[np.int64]

#: :func:`blocked`'s answers besides a leg index
NOT_BLOCKED = -1
NOT_APPLICABLE = -2  # a point inside a shrunk zone or not strictly inside the frame


@inlined
def _side(sx: float, sy: float, dx: float, dy: float, px: float, py: float) -> bool:
    """The reference's ``d[0] * (p[1] - s[1]) - d[1] * (p[0] - s[0]) > 0`` (which side of the
    line through s with direction d point p lies on, a point on it counting as negative)."""
    return dx * (py - sy) - dy * (px - sx) > 0.0


@inlined
def _crosses(
    sx: float, sy: float, gx: float, gy: float, ax: float, ay: float, bx: float, by: float
) -> bool:
    """Does segment a→b cross segment s→g (the reference's ``_crosses``, for one edge)?"""
    dx, dy = gx - sx, gy - sy
    if _side(sx, sy, dx, dy, ax, ay) == _side(sx, sy, dx, dy, bx, by):
        return False
    ex, ey = bx - ax, by - ay
    o_s = ex * (sy - ay) - ey * (sx - ax)
    o_g = ex * (gy - ay) - ey * (gx - ax)
    return o_s * o_g < 0.0


@inlined
def _find(parent: IntArray, parity: IntArray, x: int) -> tuple[int, int]:
    p = 0
    while parent[x] != x:
        p ^= parity[x]
        x = parent[x]
    return x, p


@inlined
def _edges(
    cx: FloatArray,
    cy: FloatArray,
    rs: FloatArray,
    order: IntArray,
    width: float,
    height: float,
    bounded: bool,
    u: IntArray,
    v: IntArray,
    seg: FloatArray,
    fill: bool,
) -> int:
    """The reference's edges (``_edges``): how many, and with ``fill`` their ends u–v (node
    n is OUT) and segments a→b (``seg`` rows ax, ay, bx, by).  Overlapping pairs by its sweep
    along x (the stable x-order ``order``, the same candidate bound), then the zones past a
    frame edge, each joined to OUT by the segment to its foot."""
    n = len(rs)
    xs, ys, rr = cx[order], cy[order], rs[order]
    rmax = rr.max()
    m = 0
    for i in range(n):
        lim = xs[i] + rr[i] + rmax
        j = i + 1
        while j < n and xs[j] < lim:
            reach = rr[i] + rr[j]
            ddx, ddy = xs[j] - xs[i], ys[j] - ys[i]
            if ddx * ddx + ddy * ddy < reach * reach:
                if fill:
                    u[m], v[m] = order[i], order[j]
                    seg[m, 0], seg[m, 1], seg[m, 2], seg[m, 3] = xs[i], ys[i], xs[j], ys[j]
                m += 1
            j += 1
    if not bounded:
        return m
    for k in range(n):
        for edge in range(4):
            if edge == 0:
                margin, axis, at = cx[k], 0, 0.0
            elif edge == 1:
                margin, axis, at = width - cx[k], 0, width
            elif edge == 2:
                margin, axis, at = cy[k], 1, 0.0
            else:
                margin, axis, at = height - cy[k], 1, height
            if not margin < rs[k]:
                continue
            if fill:
                fx, fy = cx[k], cy[k]
                if margin > 0.0:  # centre inside: its foot on the edge line
                    if axis == 0:
                        fx = at
                    else:
                        fy = at
                u[m], v[m] = k, n
                seg[m, 0], seg[m, 1], seg[m, 2], seg[m, 3] = cx[k], cy[k], fx, fy
            m += 1
    return m


@compiled("i8(f8[:, ::1], f8[:, ::1], f8[::1], f8, f8, b1, f8)")
def blocked(
    points: FloatArray,
    centers: FloatArray,
    radii: FloatArray,
    width: float,
    height: float,
    bounded: bool,
    shrink: float,
) -> int:
    """The first leg points[k]→points[k + 1] that the zones (each shrunk by ``shrink``, those
    left with a positive radius) cut off inside the frame ``width`` × ``height`` (unbounded
    unless ``bounded``), else NOT_BLOCKED; NOT_APPLICABLE when a point lies inside a shrunk
    zone or not strictly inside the frame."""
    n_all = len(radii)
    keep = np.empty(n_all, dtype=np.int64)
    n = 0
    for i in range(n_all):
        if radii[i] - shrink > 0.0:
            keep[n] = i
            n += 1
    cx, cy, rs = np.empty(n), np.empty(n), np.empty(n)
    for k in range(n):
        cx[k], cy[k], rs[k] = centers[keep[k], 0], centers[keep[k], 1], radii[keep[k]] - shrink
    for p in range(len(points)):
        px, py = points[p, 0], points[p, 1]
        if bounded and not (px > 0.0 and py > 0.0 and px < width and py < height):
            return NOT_APPLICABLE
        for k in range(n):
            dx, dy = px - cx[k], py - cy[k]
            if not np.sqrt(dx * dx + dy * dy) > rs[k]:
                return NOT_APPLICABLE
    if n == 0:
        return NOT_BLOCKED
    order = np.argsort(cx, kind="mergesort")
    u, v, seg = np.empty(0, dtype=np.int64), np.empty(0, dtype=np.int64), np.empty((0, 4))
    m = _edges(cx, cy, rs, order, width, height, bounded, u, v, seg, False)
    u, v, seg = np.empty(m, dtype=np.int64), np.empty(m, dtype=np.int64), np.empty((m, 4))
    _edges(cx, cy, rs, order, width, height, bounded, u, v, seg, True)
    if m < 2:  # an odd cycle needs two edges (one zone and OUT, twice) or more
        return NOT_BLOCKED
    parent = np.empty(n + 1, dtype=np.int64)
    parity = np.empty(n + 1, dtype=np.int64)
    size = np.empty(n + 1, dtype=np.int64)
    odd = np.empty(m, dtype=np.int64)
    for leg in range(len(points) - 1):
        sx, sy = points[leg, 0], points[leg, 1]
        gx, gy = points[leg + 1, 0], points[leg + 1, 1]
        any_odd = False
        for e in range(m):
            hit = _crosses(sx, sy, gx, gy, seg[e, 0], seg[e, 1], seg[e, 2], seg[e, 3])
            odd[e] = 1 if hit else 0
            any_odd = any_odd or hit
        if not any_odd:
            continue
        for x in range(n + 1):
            parent[x], parity[x], size[x] = x, 0, 1
        for e in range(m):
            rx, qx = _find(parent, parity, u[e])
            ry, qy = _find(parent, parity, v[e])
            if rx == ry:
                if qx ^ qy ^ odd[e]:
                    return leg
                continue
            if size[rx] < size[ry]:
                rx, ry = ry, rx
            parent[ry] = rx
            parity[ry] = qx ^ qy ^ odd[e]
            size[rx] += size[ry]
    return NOT_BLOCKED
