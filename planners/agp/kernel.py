"""The AGP 2D construction loop (paper Algorithm 3, lines 2–33) compiled with Numba.

A line-by-line port of :func:`planners.agp.construct.construct_reference` and its scalar
tests (:mod:`planners.agp.scalar`), which stay the reference: the same candidates in the same
order, the same floating-point operations in the same order (no fast-math, no fused
multiply-add), so the nodes are the same to the last bit.  ``math.hypot`` has no identical
libm counterpart and is ported (CPython 3.11's ``vector_norm``, :func:`py_hypot`), as is
``bisect``.  The loop is resumable: its whole state lives in the arrays the caller allocates
(:func:`planners.agp.construct.construct`), and :func:`run` advances it by at most ``batch``
steps, so the caller can ask a termination condition between batches.  Its helpers are
inlined into :func:`run` (``_blocker``, ``_nearest``, ``_hypot`` …: a call between two
compiled functions cost ≈ 9 % of a step); the public ``blocker``, ``entered``, ``nearest``
and ``py_hypot`` compile the same code for Python callers.  Importing this
module compiles it (or loads it from Numba's cache): import it where it is first needed.
Lengths [px].

Arrays (float64 unless named; N circles in all, M of them driving the advance):

* ``scene`` (``SCENE_SIZE``,): the caller sets S, E, d·d, the workspace size (inf when
  unbounded) and the clearance tolerance; the first :func:`run` adds d, |d|, d̂, r_max of the
  driving circles, d/|d|² and h_max = max r / |d|;
* ``geo`` (10, N + M): every circle sorted by t (rows ``T, X, Y, R2`` = (r − tol)², ``R``;
  ``ids`` (N,) int64 their input indices, the stable t-order), the centres and radii of every
  circle in input order then of the driving ones (``KX, KY, KR``: key k < N is input circle
  k, N + j driving circle j), and the driving circles' t and t-extent r / |d| (``TL, HL``);
* one row per stack frame (node) of ``fi`` (int64: counters, ``near`` and ``cand`` circle
  keys, tangent ray ids) and ``ff`` (the node, its foot, lines and tangent intersections);
* ``trail``: dead lines (with ``owner``, the frame that noted each), dead ends and the
  deepest chain; ``g`` (int64) the loop counters; ``active`` (bool, M) the current frame's A.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, cast

import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic
from numpy.typing import NDArray

from planners.jit import compiled, inlined
from planners.types import FloatArray

IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

# scene: set by the caller, then derived by the first run
SX, SY, GX, GY, DD, WX, WY, TOL = range(8)
DX, DY, DN, EX, EY, RMAX, CDX, CDY, HMAX = range(8, 17)
SCENE_SIZE = 17
# geo rows
T, X, Y, R2, R, KX, KY, KR, TL, HL = range(10)
GEO_ROWS = 10

_NEAR = 8  # circles ranked per node: the two nearest, then _WIDEN = 6 more
_HITS = 12  # tangent intersections of one group (two per circle)
# frame ints: removed circle, line count, next line, phase, near count, candidate count,
# tangent group, hit count, next hit, blocker hint, E tested; then near keys, candidate keys,
# ray ids
F_REM, F_NLINES, F_LINE, F_PHASE, F_NNEAR, F_NCAND, F_GROUP, F_NHITS, F_HITPOS, F_HINT = range(10)
F_TESTED = 10  # 1 once the node's segment to E was found blocked (a backtrack returns to it)
F_NEAR, F_CAND, F_RAY = 11, 11 + _NEAR, 11 + 2 * _NEAR
FRAME_INTS = F_RAY + _HITS
# frame floats: v, t_v, foot (x, y), t_j, |v̂ − v|, 4 lines; then hits (length, x, y)
V_X, V_Y, V_T, V_HX, V_HY, V_TJ, V_STEP, V_LINES = range(8)
V_HITS = 12
FRAME_FLOATS = V_HITS + 3 * _HITS
# trail columns: dead line t (owner in ``owner``), dead end (t, x, y), deepest chain (x, y)
DEAD_T, END_T, END_X, END_Y, DEEP_X, DEEP_Y = range(6)
TRAIL_COLS = 6
# loop counters: stack depth, steps taken, dead lines, dead ends, deepest chain's length
G_DEPTH, G_STEPS, G_NDEAD, G_NENDS, G_NDEEP = range(5)
COUNTERS = 5
#: run's answers: steps remain; the top node sees E; budget or stack used up
PAUSED, COMPLETE, EXHAUSTED = 0, 1, 2

# phases of a frame's successor iteration: next line (its foot), candidate circles, tangents
_ON_LINE, _ON_GROUPS, _ON_HITS = 0, 1, 2
_EPS_T = 1e-12
_MAX_SKIP = 3
_DEAD_R2 = 16.0  # _DEAD_RADIUS² [px²]
_T27 = 134217729.0  # 2**27 + 1, Veltkamp's splitter
_INF = math.inf
#: fl(fl(sqrt(fl(x·x + y·y))) · _LOWER) < hypot(x, y) while x·x + y·y neither overflows nor
#: nears underflow: the former is within 3 ulps above the exact norm, hypot within 1 below
_LOWER = 1.0 - 1e-12

# Numba signatures
_F1, _F2, _I1, _I2, _B1 = "f8[::1]", "f8[:, ::1]", "i8[::1]", "i8[:, ::1]", "b1[::1]"


def _float_bits_typer(typingctx: Any, x: Any) -> Any:
    """The IEEE bits of a float64 as an int64 (a bitcast)."""

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        return builder.bitcast(args[0], ir.IntType(64))

    return types.int64(types.float64), codegen


def _bits_float_typer(typingctx: Any, x: Any) -> Any:
    """The float64 of IEEE bits given as an int64 (a bitcast)."""

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        return builder.bitcast(args[0], ir.DoubleType())

    return types.float64(types.int64), codegen


_float_bits: Callable[[float], int] = cast(Any, intrinsic)(_float_bits_typer)
_bits_float: Callable[[int], float] = cast(Any, intrinsic)(_bits_float_typer)


@inlined
def _hypot(x: float, y: float) -> float:
    """``math.hypot(x, y)`` of CPython 3.11 (``Modules/mathmodule.c``, ``vector_norm``): the
    squares split exactly (Veltkamp), summed with compensation, one correction step.  libm's
    ``hypot`` differs from it in the last bit for about 0.6 % of inputs.  frexp's exponent
    and the scale 2**-max_e are read off the bits where both are normal (libm's frexp and
    ldexp, two calls, otherwise): the same integers and powers of two."""
    ax, ay = abs(x), abs(y)
    big = 0.0
    if ax > big:
        big = ax
    if ay > big:
        big = ay
    if math.isinf(big):
        return big
    if math.isnan(ax) or math.isnan(ay):
        return math.nan
    if big == 0.0:
        return big
    biased = (_float_bits(big) >> 52) & 0x7FF
    if 0 < biased < 2045:  # frexp's exponent and 2**-max_e from the bits (both exact)
        max_e = biased - 1022
        scale = _bits_float((1023 - max_e) << 52)
    else:
        max_e = math.frexp(big)[1]
        scale = math.ldexp(1.0, -max_e) if max_e >= -1023 else 0.0
    csum, frac1, frac2, frac3 = 1.0, 0.0, 0.0, 0.0
    if max_e >= -1023:
        for v in (ax, ay):
            x1 = v * scale
            t = x1 * _T27
            hi = t - (t - x1)
            lo = x1 - hi
            x1 = hi * hi
            old = csum
            csum += x1
            frac1 += (old - csum) + x1
            x1 = 2.0 * hi * lo
            old = csum
            csum += x1
            frac2 += (old - csum) + x1
            frac3 += lo * lo
        h = math.sqrt(csum - 1.0 + (frac1 + frac2 + frac3))
        t = h * _T27
        hi = t - (t - h)
        lo = h - hi
        x1 = -hi * hi
        old = csum
        csum += x1
        frac1 += (old - csum) + x1
        x1 = -2.0 * hi * lo
        old = csum
        csum += x1
        frac2 += (old - csum) + x1
        x1 = -lo * lo
        old = csum
        csum += x1
        frac3 += (old - csum) + x1
        x1 = csum - 1.0 + (frac1 + frac2 + frac3)
        return (h + x1 / (2.0 * h)) / scale
    for v in (ax, ay):  # a subnormal largest component
        x1 = v / big
        x1 = x1 * x1
        old = csum
        csum += x1
        frac1 += (old - csum) + x1
    return big * math.sqrt(csum - 1.0 + frac1)


@compiled("f8(f8, f8)")
def py_hypot(x: float, y: float) -> float:
    """:func:`_hypot`, compiled for Python callers (the loop inlines :func:`_hypot`)."""
    return _hypot(x, y)


@inlined
def _bisect(a: FloatArray, end: int, x: float, right: bool) -> int:
    """``bisect.bisect_right(a[:end], x)`` if ``right``, else ``bisect_left``."""
    lo, hi = 0, end
    while lo < hi:
        mid = (lo + hi) // 2
        if (not x < a[mid]) if right else a[mid] < x:
            lo = mid + 1
        else:
            hi = mid
    return lo


@inlined
def _in_xy(scene: FloatArray, x: float, y: float) -> bool:
    """:meth:`planners.agp.scalar.Circles.in_xy`."""
    return 0.0 <= x <= scene[WX] and 0.0 <= y <= scene[WY]


@inlined
def _window(
    scene: FloatArray, geo: FloatArray, n: int, ax: float, ay: float, bx: float, by: float
) -> tuple[int, int, int]:
    """:meth:`planners.agp.scalar.Circles.window` as (first, end, step) of sorted positions."""
    ta = (ax - scene[SX]) * scene[CDX] + (ay - scene[SY]) * scene[CDY]
    tb = (bx - scene[SX]) * scene[CDX] + (by - scene[SY]) * scene[CDY]
    lo, hi = (ta, tb) if ta <= tb else (tb, ta)
    i0 = _bisect(geo[T], n, lo - scene[HMAX], False)
    i1 = _bisect(geo[T], n, hi + scene[HMAX], True)
    return (i0, i1, 1) if ta <= tb else (i1 - 1, i0 - 1, -1)


@inlined
def _enters(
    geo: FloatArray, k: int, ax: float, ay: float, abx: float, aby: float, inv: float
) -> bool:
    """Does the segment from a along ab (inv = 1 / |ab|², or 0) enter sorted circle k?"""
    acx, acy = geo[X, k] - ax, geo[Y, k] - ay
    u = (acx * abx + acy * aby) * inv
    # the reference's 0.0 if u < 0.0 else (1.0 if u > 1.0 else u), bit for bit (NaN and
    # -0.0 kept) as two selects: Numba compiles the nested ternary to branches, which
    # mispredict on circles behind and beyond the segment
    u = np.minimum(np.maximum(u, 0.0), 1.0)
    ox, oy = acx - u * abx, acy - u * aby
    return ox * ox + oy * oy < geo[R2, k]


@inlined
def _blocker(
    scene: FloatArray,
    geo: FloatArray,
    n: int,
    ax: float,
    ay: float,
    bx: float,
    by: float,
    hint: int,
) -> int:
    """:meth:`planners.agp.scalar.Circles.blocker` over the ``n`` circles: a sorted position
    of a circle that a→b enters, or −1 when it clears them all (``hint`` ≥ 0 goes first)."""
    abx, aby = bx - ax, by - ay
    den = abx * abx + aby * aby
    inv = 1.0 / den if den > 0.0 else 0.0
    if hint >= 0 and _enters(geo, hint, ax, ay, abx, aby, inv):
        return hint
    k, end, step = _window(scene, geo, n, ax, ay, bx, by)
    while k != end:  # range(first, end, step) without its trip count's division
        if _enters(geo, k, ax, ay, abx, aby, inv):
            return k
        k += step
    return -1


@compiled(f"i8({_F1}, {_F2}, i8, f8, f8, f8, f8, i8)")
def blocker(
    scene: FloatArray,
    geo: FloatArray,
    n: int,
    ax: float,
    ay: float,
    bx: float,
    by: float,
    hint: int,
) -> int:
    """:func:`_blocker`, compiled for Python callers (the loop inlines :func:`_blocker`)."""
    return _blocker(scene, geo, n, ax, ay, bx, by, hint)


@inlined
def _insert(gaps: FloatArray, keys: IntArray, base: int, n: int, gap: float, key: int) -> int:
    """Insert (gap, key) into the first ``n`` rows of ``gaps`` and ``keys[base:]``, sorted,
    keeping at most ``len(gaps)`` (Python's ``best.append(item); best.sort(); del
    best[cap:]``); the new count."""
    cap = len(gaps)
    if n >= cap and not (gap < gaps[n - 1] or (gap == gaps[n - 1] and key < keys[base + n - 1])):
        return n
    j = n if n < cap else cap - 1
    while j > 0 and (gap < gaps[j - 1] or (gap == gaps[j - 1] and key < keys[base + j - 1])):
        gaps[j] = gaps[j - 1]
        keys[base + j] = keys[base + j - 1]
        j -= 1
    gaps[j] = gap
    keys[base + j] = key
    return n + 1 if n < cap else cap


@inlined
def _entered(
    scene: FloatArray,
    geo: FloatArray,
    ids: IntArray,
    ax: float,
    ay: float,
    bx: float,
    by: float,
    keys: IntArray,
    base: int,
    gaps: FloatArray,
) -> int:
    """The first ``len(gaps)`` of :meth:`planners.agp.scalar.Circles.entered` (the input
    indices of the circles a→b enters, by (surface gap from a, index)) into
    ``keys[base:]``; their count."""
    abx, aby = bx - ax, by - ay
    den = abx * abx + aby * aby
    inv = 1.0 / den if den > 0.0 else 0.0
    count = 0
    k, end, step = _window(scene, geo, len(ids), ax, ay, bx, by)
    while k != end:  # range(first, end, step) without its trip count's division
        if _enters(geo, k, ax, ay, abx, aby, inv):
            gap = _hypot(geo[X, k] - ax, geo[Y, k] - ay) - geo[R, k]
            count = _insert(gaps, keys, base, count, gap, ids[k])
        k += step
    return count


@compiled(f"i8({_F1}, {_F2}, {_I1}, f8, f8, f8, f8, {_I1}, i8, {_F1})")
def entered(
    scene: FloatArray,
    geo: FloatArray,
    ids: IntArray,
    ax: float,
    ay: float,
    bx: float,
    by: float,
    keys: IntArray,
    base: int,
    gaps: FloatArray,
) -> int:
    """:func:`_entered`, compiled for Python callers (the loop inlines :func:`_entered`)."""
    return _entered(scene, geo, ids, ax, ay, bx, by, keys, base, gaps)


@inlined
def _nearest(
    scene: FloatArray,
    geo: FloatArray,
    n: int,
    active: BoolArray,
    x: float,
    y: float,
    t_min: float,
    keys: IntArray,
    base: int,
    gaps: FloatArray,
) -> int:
    """:func:`planners.agp.construct._nearest`: the ``len(gaps)`` active driving circles
    with t + extent > ``t_min`` nearest to (x, y), by (surface distance, index), into
    ``keys[base:]``; their count (``n`` circles in all)."""
    m = len(active)
    cap = len(gaps)
    dn = scene[DN]
    tp = ((x - scene[SX]) * scene[DX] + (y - scene[SY]) * scene[DY]) / (dn * dn)
    slack = scene[RMAX] + 1e-9 * (1.0 + dn)
    count = 0
    worst = _INF
    lo = _bisect(geo[TL], m, tp, False) - 1
    hi = lo + 1
    while lo >= 0 or hi < m:
        b_lo = (tp - geo[TL, lo]) * dn - slack if lo >= 0 else _INF
        b_hi = (geo[TL, hi] - tp) * dn - slack if hi < m else _INF
        if b_lo <= b_hi:
            if b_lo > worst:
                break
            k = lo
            lo -= 1
        else:
            if b_hi > worst:
                break
            k = hi
            hi += 1
        if active[k] and geo[TL, k] + geo[HL, k] > t_min:
            ox, oy = geo[KX, n + k] - x, geo[KY, n + k] - y
            if count >= cap:  # a gap bound below by one that already loses (the rounded
                # subtraction is monotone) would not be inserted: skip its hypot
                dd = ox * ox + oy * oy
                if 1e-200 < dd < _INF and math.sqrt(dd) * _LOWER - geo[KR, n + k] > worst:
                    continue
            gap = _hypot(ox, oy) - geo[KR, n + k]
            count = _insert(gaps, keys, base, count, gap, k)
            if count >= cap:
                worst = gaps[cap - 1]
    return count


@compiled(f"i8({_F1}, {_F2}, i8, {_B1}, f8, f8, f8, {_I1}, i8, {_F1})")
def nearest(
    scene: FloatArray,
    geo: FloatArray,
    n: int,
    active: BoolArray,
    x: float,
    y: float,
    t_min: float,
    keys: IntArray,
    base: int,
    gaps: FloatArray,
) -> int:
    """:func:`_nearest`, compiled for Python callers (the loop inlines :func:`_nearest`)."""
    return _nearest(scene, geo, n, active, x, y, t_min, keys, base, gaps)


@inlined
def _hits(
    scene: FloatArray, geo: FloatArray, fi: IntArray, ff: FloatArray, lo: int, hi: int
) -> int:
    """:meth:`planners.agp.scalar.TangentRays.hits` for the frame's (rows ``fi``, ``ff``)
    candidates ``lo:hi``: the forward intersections (ray length, x, y) of their tangents from
    v with the line ``V_STEP`` ahead, and their ray ids 2·key + side, sorted by (length, ray
    id); their count."""
    vx, vy, step = ff[V_X], ff[V_Y], ff[V_STEP]
    ex, ey = scene[EX], scene[EY]
    count = 0
    # each circle's two tangents from one direction (the reference's side-major insertion
    # order does not matter: the (length, ray id) pairs are distinct, the sort is total)
    for c in range(lo, hi):
        key = fi[F_CAND + c]
        r = geo[KR, key]
        rx, ry = geo[KX, key] - vx, geo[KY, key] - vy
        dist = math.sqrt(rx * rx + ry * ry)
        if not dist > r:
            continue
        ux, uy = rx / dist, ry / dist
        sb = r / dist
        q = 1.0 - sb * sb
        cb = math.sqrt(q if q > 0.0 else 0.0)
        for side in range(2):
            if side == 0:
                wx, wy = ux * cb - uy * sb, ux * sb + uy * cb
            else:
                wx, wy = ux * cb + uy * sb, -ux * sb + uy * cb
            proj = wx * ex + wy * ey
            if not proj > 1e-9:
                continue
            s = step / proj
            ray = 2 * key + side
            j = count
            while j > 0:
                prev = V_HITS + 3 * (j - 1)
                if not (s < ff[prev] or (s == ff[prev] and ray < fi[F_RAY + j - 1])):
                    break
                ff[prev + 3], ff[prev + 4], ff[prev + 5] = ff[prev], ff[prev + 1], ff[prev + 2]
                fi[F_RAY + j] = fi[F_RAY + j - 1]
                j -= 1
            at = V_HITS + 3 * j
            ff[at], ff[at + 1], ff[at + 2] = s, vx + s * wx, vy + s * wy
            fi[F_RAY + j] = ray
            count += 1
    return count


@inlined
def _push(
    geo: FloatArray,
    active: BoolArray,
    fi: IntArray,
    ff: FloatArray,
    x: float,
    y: float,
    tv: float,
    removed: int,
) -> None:
    """Open the frame (rows ``fi``, ``ff``) at node (x, y), t_v, under the current mask: its
    lines are the next ``_MAX_SKIP`` active driving circles strictly ahead, then E's."""
    m = len(active)
    ff[V_X], ff[V_Y], ff[V_T] = x, y, tv
    count = 0
    for k in range(_bisect(geo[TL], m, tv + _EPS_T, True), m):
        if count == _MAX_SKIP:
            break
        if active[k]:
            ff[V_LINES + count] = geo[TL, k]
            count += 1
    ff[V_LINES + count] = 1.0
    fi[F_REM], fi[F_NLINES], fi[F_LINE], fi[F_PHASE] = removed, count + 1, 0, _ON_LINE
    fi[F_NNEAR], fi[F_HINT], fi[F_TESTED] = -1, -1, 0


@inlined
def _successor(
    scene: FloatArray,
    geo: FloatArray,
    ids: IntArray,
    active: BoolArray,
    fi: IntArray,
    ff: FloatArray,
    gaps: FloatArray,
) -> tuple[bool, float, float, float]:
    """The next candidate (x, y, t_j) of the frame (rows ``fi``, ``ff``) in the order of
    :func:`planners.agp.construct._successors`, or (False, …) once they are exhausted."""
    n = len(ids)
    vx, vy, tv = ff[V_X], ff[V_Y], ff[V_T]
    while True:
        phase = fi[F_PHASE]
        if phase == _ON_LINE:  # the foot v̂ on the next line
            line = fi[F_LINE]
            if line >= fi[F_NLINES]:
                return False, 0.0, 0.0, 0.0
            tj = ff[V_LINES + line]
            if tj <= tv + _EPS_T:
                fi[F_LINE] = line + 1
                continue
            hx, hy = vx + (tj - tv) * scene[DX], vy + (tj - tv) * scene[DY]
            ff[V_HX], ff[V_HY], ff[V_TJ], ff[V_STEP] = hx, hy, tj, (tj - tv) * scene[DN]
            fi[F_PHASE] = _ON_GROUPS
            if _blocker(scene, geo, n, vx, vy, hx, hy, -1) < 0 and _in_xy(scene, hx, hy):
                return True, hx, hy, tj
        elif phase == _ON_GROUPS:  # the circles entering v→v̂, then the active near ones
            if fi[F_NNEAR] < 0:
                fi[F_NNEAR] = _nearest(scene, geo, n, active, vx, vy, tv, fi, F_NEAR, gaps)
            count = _entered(scene, geo, ids, vx, vy, ff[V_HX], ff[V_HY], fi, F_CAND, gaps)
            for j in range(fi[F_NNEAR]):
                if count == _NEAR:
                    break
                fi[F_CAND + count] = n + fi[F_NEAR + j]
                count += 1
            fi[F_NCAND], fi[F_GROUP], fi[F_HITPOS] = count, 0, 0
            if count == 0:
                fi[F_PHASE], fi[F_LINE] = _ON_LINE, fi[F_LINE] + 1
            else:
                fi[F_PHASE], fi[F_NHITS] = _ON_HITS, _hits(scene, geo, fi, ff, 0, min(2, count))
        else:  # the tangent intersections of the current group, shortest first
            while fi[F_HITPOS] < fi[F_NHITS]:
                at = V_HITS + 3 * fi[F_HITPOS]
                fi[F_HITPOS] += 1
                px, py = ff[at + 1], ff[at + 2]
                if not _in_xy(scene, px, py):
                    continue
                hit = _blocker(scene, geo, n, vx, vy, px, py, fi[F_HINT])
                if hit < 0:
                    return True, px, py, ff[V_TJ]
                fi[F_HINT] = hit
            count = fi[F_NCAND]
            if fi[F_GROUP] == 0 and count > 2:
                fi[F_GROUP], fi[F_HITPOS] = 1, 0
                fi[F_NHITS] = _hits(scene, geo, fi, ff, 2, count)
            else:
                fi[F_PHASE], fi[F_LINE] = _ON_LINE, fi[F_LINE] + 1


@inlined
def _promising(
    trail: FloatArray, owner: IntArray, g: IntArray, d: int, x: float, y: float, tj: float
) -> bool:
    """:func:`planners.agp.construct._promising` for a candidate of frame ``d``: not on a
    line where one of d's children died, nor within ``_DEAD_RADIUS`` of a dead end on it."""
    j = g[G_NDEAD] - 1
    while j >= 0 and owner[j] == d:
        if trail[j, DEAD_T] == tj:
            return False
        j -= 1
    for e in range(g[G_NENDS]):
        if trail[e, END_T] == tj:
            ex, ey = x - trail[e, END_X], y - trail[e, END_Y]
            if not ex * ex + ey * ey > _DEAD_R2:
                return False
    return True


@inlined
def _prepare(
    scene: FloatArray,
    geo: FloatArray,
    ids: IntArray,
    every_c: FloatArray,
    every_r: FloatArray,
    every_t: FloatArray,
    centers: FloatArray,
    radii: FloatArray,
    t: FloatArray,
) -> None:
    """Fill the derived ``scene`` scalars and ``geo`` (the module docstring)."""
    n, m = len(every_r), len(radii)
    sx, sy, dd = scene[SX], scene[SY], scene[DD]
    dx, dy = scene[GX] - sx, scene[GY] - sy
    dn = math.sqrt(dd)
    rmax = 0.0
    for k in range(m):
        rmax = max(rmax, radii[k])
    rall = 0.0
    for k in range(n):
        rall = max(rall, every_r[k])
    scene[DX], scene[DY], scene[DN], scene[EX], scene[EY] = dx, dy, dn, dx / dn, dy / dn
    scene[RMAX], scene[CDX], scene[CDY], scene[HMAX] = rmax, dx / dd, dy / dd, rall / dn
    for j in range(n):
        k = ids[j]
        q = every_r[k] - scene[TOL]
        q = q if q > 0.0 else 0.0
        geo[T, j], geo[X, j], geo[Y, j] = every_t[k], every_c[k, 0], every_c[k, 1]
        geo[R2, j], geo[R, j] = q * q, every_r[k]
        geo[KX, j], geo[KY, j], geo[KR, j] = every_c[j, 0], every_c[j, 1], every_r[j]
    for k in range(m):
        geo[KX, n + k], geo[KY, n + k], geo[KR, n + k] = centers[k, 0], centers[k, 1], radii[k]
        geo[TL, k], geo[HL, k] = t[k], radii[k] / dn


@compiled(
    f"i8({_F1}, {_F2}, {_I1}, {_F2}, {_F1}, {_F1}, {_F2}, {_F1}, {_F1}, "
    f"{_I2}, {_F2}, {_F2}, {_I1}, {_I1}, {_B1}, i8, i8)"
)
def run(
    scene: FloatArray,
    geo: FloatArray,
    ids: IntArray,
    every_c: FloatArray,
    every_r: FloatArray,
    every_t: FloatArray,
    centers: FloatArray,
    radii: FloatArray,
    t: FloatArray,
    fi: IntArray,
    ff: FloatArray,
    trail: FloatArray,
    owner: IntArray,
    g: IntArray,
    active: BoolArray,
    budget: int,
    batch: int,
) -> int:
    """Advance the construction by at most ``batch`` of its ``budget`` steps (advance or
    backtrack): PAUSED (steps remain), COMPLETE (the top node sees E) or EXHAUSTED.

    The first call (``g`` all zero) fills ``scene`` and ``geo`` from every circle
    (``every_c, every_r``, their t ``every_t`` and stable t-order ``ids``) and the driving
    ones (``centers, radii, t``, sorted by t), and opens the frame at S.
    """
    n = len(ids)
    if g[G_DEPTH] == 0:
        _prepare(scene, geo, ids, every_c, every_r, every_t, centers, radii, t)
        active[:] = True
        _push(geo, active, fi[0], ff[0], scene[SX], scene[SY], 0.0, -1)
        g[G_DEPTH], g[G_NDEEP] = 1, 1
        trail[0, DEEP_X], trail[0, DEEP_Y] = scene[SX], scene[SY]
    gx, gy = scene[GX], scene[GY]
    gaps = np.empty(_NEAR)
    for _ in range(batch):
        if g[G_STEPS] >= budget:
            return EXHAUSTED
        g[G_STEPS] += 1
        d = g[G_DEPTH] - 1
        vx, vy = ff[d, V_X], ff[d, V_Y]
        if fi[d, F_TESTED] == 0:  # a node the loop comes back to was tested before
            if _blocker(scene, geo, n, vx, vy, gx, gy, -1) < 0:
                return COMPLETE
            fi[d, F_TESTED] = 1
        while True:
            found, hx, hy, tj = _successor(scene, geo, ids, active, fi[d], ff[d], gaps)
            if not found or _promising(trail, owner, g, d, hx, hy, tj):
                break
        if not found:  # back to the parent, which notes the dead line and the dead end
            if fi[d, F_REM] >= 0:
                active[fi[d, F_REM]] = True
            while g[G_NDEAD] > 0 and owner[g[G_NDEAD] - 1] == d:
                g[G_NDEAD] -= 1
            g[G_DEPTH] = d
            if d == 0:
                return EXHAUSTED
            k = g[G_NDEAD]
            trail[k, DEAD_T], owner[k] = ff[d, V_T], d - 1
            e = g[G_NENDS]
            trail[e, END_T], trail[e, END_X], trail[e, END_Y] = ff[d, V_T], vx, vy
            g[G_NDEAD], g[G_NENDS] = k + 1, e + 1
            continue
        removed = -1  # ClosestObstacle(V_end, A) leaves A
        if _nearest(scene, geo, n, active, hx, hy, -_INF, fi[d + 1], F_REM, gaps[:1]) > 0:
            removed = fi[d + 1, F_REM]
            active[removed] = False
        _push(geo, active, fi[d + 1], ff[d + 1], hx, hy, tj, removed)
        g[G_DEPTH] = d + 2
        if d + 2 > g[G_NDEEP]:
            for j in range(d + 2):
                trail[j, DEEP_X], trail[j, DEEP_Y] = ff[j, V_X], ff[j, V_Y]
            g[G_NDEEP] = d + 2
    return PAUSED if g[G_STEPS] < budget else EXHAUSTED


@compiled(f"f8({_F2}, {_F1}, f8, f8)")
def clearance(centers: FloatArray, radii: FloatArray, x: float, y: float) -> float:
    """:func:`planners.geometry.point_clearance` of one point: min ‖c − p‖ − r [px]
    (+inf without circles), to the last bit."""
    best = _INF
    for k in range(len(radii)):
        dx, dy = centers[k, 0] - x, centers[k, 1] - y
        gap = math.sqrt(dx * dx + dy * dy) - radii[k]
        best = min(best, gap)
    return best


@compiled(f"{_F2}({_F2}, f8)")
def waypoints(nodes: FloatArray, spacing: float) -> FloatArray:
    """:func:`planners.geometry.insert_waypoints` of a 2D polyline (≥ 2 nodes), to the last
    bit: segment k in ``max(ceil(len_k / spacing), 1)`` equal pieces [px]."""
    segs = len(nodes) - 1
    pieces = np.empty(segs, dtype=np.int64)
    total = 0
    for k in range(segs):
        sx, sy = nodes[k + 1, 0] - nodes[k, 0], nodes[k + 1, 1] - nodes[k, 1]
        p = math.ceil(math.sqrt(sx * sx + sy * sy) / spacing)
        pieces[k] = max(p, 1)
        total += pieces[k]
    out = np.empty((total + 1, 2))
    j = 0
    for k in range(segs):
        sx, sy = nodes[k + 1, 0] - nodes[k, 0], nodes[k + 1, 1] - nodes[k, 1]
        for i in range(pieces[k]):
            frac = float(i) / float(pieces[k])
            out[j, 0], out[j, 1] = nodes[k, 0] + frac * sx, nodes[k, 1] + frac * sy
            j += 1
    out[total, 0], out[total, 1] = nodes[segs, 0], nodes[segs, 1]
    return out
