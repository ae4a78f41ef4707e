"""Scalar circle tests for the AGP 2D construction loop (paper Algorithm 3, Eq. 8).

The loop works on a handful of circles per step, where numpy's per-call overhead would
dominate, so these helpers run on Python floats.  Lengths [px].
"""

from __future__ import annotations

import math
from bisect import bisect_left, bisect_right

import numpy as np

from planners.geometry import CLEARANCE_TOL
from planners.types import FloatArray


class Circles:
    """All safety circles as Python floats, with the scalar segment tests of the loop.

    ``cl, cyl, rl`` are in input order; ``xs, ys, r2s, rs, ids`` are sorted by the
    projection t on S→E (``ts``), so a segment only visits the circles whose t-extent
    (≤ ``hmax``) can reach its own t-range.  Entering means distance² < (r − tol)².
    """

    def __init__(
        self,
        centers: FloatArray,
        radii: FloatArray,
        bounds: FloatArray | None,
        start: FloatArray,
        d: FloatArray,
    ) -> None:
        self.wx, self.wy = (math.inf, math.inf) if bounds is None else map(float, bounds[:2])
        r2 = (np.maximum(radii - CLEARANCE_TOL, 0.0)) ** 2
        self.cl: list[float] = centers[:, 0].tolist()
        self.cyl: list[float] = centers[:, 1].tolist()
        self.rl: list[float] = radii.tolist()
        dd = float(d @ d)
        self.sx, self.sy = float(start[0]), float(start[1])
        self.dx, self.dy = float(d[0]) / dd, float(d[1]) / dd
        t = (centers - start) @ d / dd
        order = np.argsort(t, kind="stable")
        self.ts: list[float] = t[order].tolist()
        self.xs: list[float] = centers[order, 0].tolist()
        self.ys: list[float] = centers[order, 1].tolist()
        self.r2s: list[float] = r2[order].tolist()
        self.rs: list[float] = radii[order].tolist()
        self.ids: list[int] = order.tolist()
        self.hmax = float(radii.max(initial=0.0)) / math.sqrt(dd)

    def in_xy(self, x: float, y: float) -> bool:
        """Is the point (x, y) inside the workspace (if bounded)?"""
        return 0.0 <= x <= self.wx and 0.0 <= y <= self.wy

    def window(self, ax: float, ay: float, bx: float, by: float) -> range:
        """Sorted positions of the circles whose t-extent can reach segment a→b, nearest a first."""
        ta = (ax - self.sx) * self.dx + (ay - self.sy) * self.dy
        tb = (bx - self.sx) * self.dx + (by - self.sy) * self.dy
        lo, hi = (ta, tb) if ta <= tb else (tb, ta)
        i0 = bisect_left(self.ts, lo - self.hmax)
        i1 = bisect_right(self.ts, hi + self.hmax)
        return range(i0, i1) if ta <= tb else range(i1 - 1, i0 - 1, -1)

    def entered(self, ax: float, ay: float, bx: float, by: float) -> list[tuple[float, int]]:
        """Circles the single segment a→b enters, as (surface gap from a, index), sorted.

        The order equals a stable argsort of ``‖c − a‖ − r`` over the entered circles.
        """
        abx, aby = bx - ax, by - ay
        den = abx * abx + aby * aby
        inv = 1.0 / den if den > 0.0 else 0.0
        xs, ys, r2s = self.xs, self.ys, self.r2s
        out = []
        for k in self.window(ax, ay, bx, by):
            acx, acy = xs[k] - ax, ys[k] - ay
            u = (acx * abx + acy * aby) * inv
            u = 0.0 if u < 0.0 else (1.0 if u > 1.0 else u)
            ox, oy = acx - u * abx, acy - u * aby
            if ox * ox + oy * oy < r2s[k]:
                out.append((math.hypot(acx, acy) - self.rs[k], self.ids[k]))
        out.sort()
        return out

    def clear_xy(self, ax: float, ay: float, bx: float, by: float) -> bool:
        """Does the single segment a→b stay outside every circle?"""
        return self.blocker(ax, ay, bx, by) < 0

    def blocker(self, ax: float, ay: float, bx: float, by: float, hint: int = -1) -> int:
        """Sorted position of a circle the segment a→b enters, or −1 when it clears all.

        The circle at position ``hint`` (e.g. the last blocker seen from the same node) is
        tested first, then the t-window; the verdict does not depend on the order.
        """
        abx, aby = bx - ax, by - ay
        den = abx * abx + aby * aby
        inv = 1.0 / den if den > 0.0 else 0.0
        xs, ys, r2s = self.xs, self.ys, self.r2s
        if hint >= 0:
            acx, acy = xs[hint] - ax, ys[hint] - ay
            u = (acx * abx + acy * aby) * inv
            u = 0.0 if u < 0.0 else (1.0 if u > 1.0 else u)
            ox, oy = acx - u * abx, acy - u * aby
            if ox * ox + oy * oy < r2s[hint]:
                return hint
        for k in self.window(ax, ay, bx, by):
            acx, acy = xs[k] - ax, ys[k] - ay
            u = (acx * abx + acy * aby) * inv
            u = 0.0 if u < 0.0 else (1.0 if u > 1.0 else u)
            ox, oy = acx - u * abx, acy - u * aby
            if ox * ox + oy * oy < r2s[k]:
                return k
        return -1


class TangentRays:
    """Tangent directions from one node v to circles, cached per circle (paper Eq. 8).

    Circles are given by key into the lists ``kx, ky, kr`` (centre, radius [px]).
    Directions are u rotated by ±arcsin(r/d); the line L_j lies ``step`` [px] ahead of v
    along d̂, so the ray parameter is step / (w·d̂).
    """

    def __init__(
        self,
        vx: float,
        vy: float,
        ex: float,
        ey: float,
        circles: tuple[list[float], list[float], list[float]],
    ) -> None:
        self.vx, self.vy, self.ex, self.ey = vx, vy, ex, ey
        self.kx, self.ky, self.kr = circles
        self.cache: dict[int, tuple[float, float, float, float, float, float] | None] = {}

    def _dirs(self, key: int) -> tuple[float, float, float, float, float, float] | None:
        """(w1, w1·d̂, w2, w2·d̂) of circle ``key``; None when v is not outside it."""
        r = self.kr[key]
        rx, ry = self.kx[key] - self.vx, self.ky[key] - self.vy
        dist = math.sqrt(rx * rx + ry * ry)
        if not dist > r:
            return None
        ux, uy = rx / dist, ry / dist
        sb = r / dist
        cb = math.sqrt(max(0.0, 1.0 - sb * sb))
        w1x, w1y = ux * cb - uy * sb, ux * sb + uy * cb
        w2x, w2y = ux * cb + uy * sb, -ux * sb + uy * cb
        return w1x, w1y, w1x * self.ex + w1y * self.ey, w2x, w2y, w2x * self.ex + w2y * self.ey

    def hits(self, keys: list[int], step: float) -> list[tuple[float, int, float, float]]:
        """Forward intersections of the tangents to ``keys`` with L_j, shortest first.

        Rows (ray length, ray id, x, y); the ray id ``2·key + side`` names the tangent.
        Order: all first tangents, then all second ones, stably sorted by length.
        """
        cache, vx, vy = self.cache, self.vx, self.vy
        found: list[tuple[float, int, float, float]] = []
        for side in (0, 3):
            for key in keys:
                if key not in cache:
                    cache[key] = self._dirs(key)
                dd = cache[key]
                if dd is None or not dd[side + 2] > 1e-9:
                    continue
                s = step / dd[side + 2]
                found.append((s, 2 * key + (side > 0), vx + s * dd[side], vy + s * dd[side + 1]))
        found.sort()
        return found
