"""Shorter AGP 2D paths: a shortcut pass and a coarse grid search, compiled with Numba.

Both serve AGP 2D's ``short`` mode (:class:`planners.agp.agp2d.Mode`), not the paper's
Algorithm 3 as written (its ``faithful`` mode uses neither):

* :func:`shortcut` pulls a valid polyline taut over its own samples: the polyline is
  resampled every ``spacing`` [px], then, from an anchor, the walk advances over the samples
  while the straight segment from the anchor stays clear of every zone, and the last clear
  sample becomes the next node (repeated ``passes`` times).  Every new segment passes the
  exact segment–circle test, and a segment that is not tested is a piece of an input
  segment, so a valid input gives a valid output, no longer than the input.
* :func:`grid_path` is the cheap repair for a construction that stops in a pocket: A* over
  the 8-connected centres of square cells of side ``g`` [px] that lie outside every zone,
  joined to S and E by exactly tested segments.  A move between two cells that lie wholly
  outside every zone (centre clearance ≥ g/√2) runs inside them and is not tested; every
  other move is tested exactly, so every grid path is valid as it stands.  A passage that no
  row of cell centres threads is missed, and the exact planner repairs those scenes.  A
  search from E's side beside it ends a hopeless search early, when E lies in a small pocket.

Circles arrive sorted by x (:func:`sorted_circles`), so a segment is tested only against the
circles whose x-extent reaches its own.  Lengths [px].  Importing this module compiles it (or
loads it from Numba's cache): import it where it is first needed, as
:func:`planners.agp.agp2d.compiled_shorten` does.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from planners.geometry import CLEARANCE_TOL
from planners.jit import compiled, inlined
from planners.types import FloatArray

IntArray = NDArray[np.int64]

_F1, _F2 = "f8[::1]", "f8[:, ::1]"
_HALF_DIAGONAL = 0.5 * math.sqrt(2.0)
_TOL = CLEARANCE_TOL
_MARGIN = 1e-6  # [px] added to the cell's reach against round-off
#: cells within this many steps of S (or E) in each axis are tried as its first (last) cell
_REACH = 2
_NEAR = 4  # circles remembered per cell for its moves' tests


@compiled(f"{_F2}({_F2}, {_F1})")
def sorted_circles(centers: FloatArray, radii: FloatArray) -> FloatArray:
    """Rows x, y, (r − tol)² and r [px] of every circle, sorted by x (stable), as one (4, N)
    array for :func:`shortcut`, :func:`path_free` and :func:`grid_path`."""
    order = np.argsort(centers[:, 0], kind="mergesort")
    out = np.empty((4, len(radii)))
    for j in range(len(radii)):
        k = order[j]
        q = radii[k] - _TOL
        q = q if q > 0.0 else 0.0
        out[0, j], out[1, j], out[2, j], out[3, j] = centers[k, 0], centers[k, 1], q * q, radii[k]
    return out


@inlined
def _free(circ: FloatArray, rmax: float, ax: float, ay: float, bx: float, by: float) -> bool:
    """Does the segment a→b stay outside every circle (distance ≥ r − tol), the predicate of
    :func:`planners.geometry.segments_blocked`?"""
    n = circ.shape[1]
    lo = (ax if ax < bx else bx) - rmax
    hi = (bx if ax < bx else ax) + rmax
    first, last = 0, n
    while first < last:  # bisect_left on x
        mid = (first + last) // 2
        if circ[0, mid] < lo:
            first = mid + 1
        else:
            last = mid
    ylo = (ay if ay < by else by) - rmax
    yhi = (by if ay < by else ay) + rmax
    abx, aby = bx - ax, by - ay
    den = abx * abx + aby * aby
    inv = 1.0 / den if den > 0.0 else 0.0
    for k in range(first, n):
        if circ[0, k] > hi:
            break
        if circ[1, k] < ylo or circ[1, k] > yhi:
            continue
        acx, acy = circ[0, k] - ax, circ[1, k] - ay
        u = (acx * abx + acy * aby) * inv
        u = 0.0 if u < 0.0 else (1.0 if u > 1.0 else u)
        ox, oy = acx - u * abx, acy - u * aby
        if ox * ox + oy * oy < circ[2, k]:
            return False
    return True


@inlined
def _enters(circ: FloatArray, k: int, ax: float, ay: float, bx: float, by: float) -> bool:
    """Does the segment a→b enter sorted circle k (distance < r − tol)?"""
    abx, aby = bx - ax, by - ay
    den = abx * abx + aby * aby
    inv = 1.0 / den if den > 0.0 else 0.0
    acx, acy = circ[0, k] - ax, circ[1, k] - ay
    u = (acx * abx + acy * aby) * inv
    u = 0.0 if u < 0.0 else (1.0 if u > 1.0 else u)
    ox, oy = acx - u * abx, acy - u * aby
    return ox * ox + oy * oy < circ[2, k]


@inlined
def _move_free(
    circ: FloatArray,
    rmax: float,
    near: IntArray,
    count: IntArray,
    u: int,
    v: int,
    ax: float,
    ay: float,
    bx: float,
    by: float,
) -> bool:
    """Does the move between the centres a, b of adjacent cells u, v clear every circle?

    The move lies in the two (closed) cells, so only a circle reaching into one of them,
    i.e. one on its ``near`` list, can block it; a cell with more than ``_NEAR`` such
    circles sends the move to the full test."""
    if count[u] > _NEAR or count[v] > _NEAR:
        return _free(circ, rmax, ax, ay, bx, by)
    for w in (u, v):
        for q in range(count[w]):
            if _enters(circ, near[w, q], ax, ay, bx, by):
                return False
    return True


@compiled(f"b1({_F2}, {_F2}, f8)")
def path_free(path: FloatArray, circ: FloatArray, rmax: float) -> bool:
    """Does every segment of the polyline clear every circle (:func:`_free`)?"""
    for k in range(len(path) - 1):
        if not _free(circ, rmax, path[k, 0], path[k, 1], path[k + 1, 0], path[k + 1, 1]):
            return False
    return True


@inlined
def _resample(path: FloatArray, spacing: float) -> FloatArray:
    """The polyline with each segment cut into max(ceil(len / spacing), 1) equal pieces."""
    segs = len(path) - 1
    total = 0
    for k in range(segs):
        sx, sy = path[k + 1, 0] - path[k, 0], path[k + 1, 1] - path[k, 1]
        total += max(int(math.ceil(math.sqrt(sx * sx + sy * sy) / spacing)), 1)
    out = np.empty((total + 1, 2))
    j = 0
    for k in range(segs):
        sx, sy = path[k + 1, 0] - path[k, 0], path[k + 1, 1] - path[k, 1]
        pieces = max(int(math.ceil(math.sqrt(sx * sx + sy * sy) / spacing)), 1)
        for i in range(pieces):
            frac = i / pieces
            out[j, 0], out[j, 1] = path[k, 0] + frac * sx, path[k, 1] + frac * sy
            j += 1
    out[total, 0], out[total, 1] = path[segs, 0], path[segs, 1]
    return out


@compiled(f"{_F2}({_F2}, {_F2}, f8, f8, i8)")
def shortcut(
    path: FloatArray, circ: FloatArray, rmax: float, spacing: float, passes: int
) -> FloatArray:
    """The valid polyline ``path`` (≥ 2 points) pulled taut over its samples (module
    docstring): the nodes of the shorter path, from path[0] to path[-1].  ``circ``:
    :func:`sorted_circles`; ``rmax`` their largest radius; ``spacing`` [px] of the samples."""
    cur = path
    for _ in range(passes):
        pts = _resample(cur, spacing)
        m = len(pts)
        keep = np.empty(m, dtype=np.int64)
        keep[0] = 0
        count, i = 1, 0
        while i < m - 1:
            j = i + 1
            ax, ay = pts[i, 0], pts[i, 1]
            while j + 1 < m and _free(circ, rmax, ax, ay, pts[j + 1, 0], pts[j + 1, 1]):
                j += 1
            keep[count] = j
            count += 1
            i = j
        nxt = np.empty((count, 2))
        for k in range(count):
            nxt[k, 0], nxt[k, 1] = pts[keep[k], 0], pts[keep[k], 1]
        if len(nxt) == len(cur):
            return nxt
        cur = nxt
    return cur


@compiled(f"{_F2}({_F2}, {_F2}, f8, i8, i8)")
def relax(path: FloatArray, circ: FloatArray, rmax: float, sweeps: int, steps: int) -> FloatArray:
    """The valid polyline ``path`` with each interior corner v (between a and b) pulled
    taut: dropped when a→b is clear, else moved towards the midpoint of a and b, then along
    v→b and along v→a, each as far as its segments stay clear (bisection, ``steps``
    halvings; ``sweeps`` sweeps).  A corner moved along such a line shortens the path
    (triangle inequality), sliding along v→b keeps p→b a piece of v→b (likewise for a), and
    every other segment is tested, so the result is valid and no longer than the input.
    Endpoints stay."""
    cur = path.copy()
    keep = np.ones(len(cur), dtype=np.bool_)
    for _ in range(sweeps):
        moved = False
        prev = 0
        for i in range(1, len(cur) - 1):
            if not keep[i]:
                continue
            nxt = i + 1
            while not keep[nxt]:
                nxt += 1
            ax, ay = cur[prev, 0], cur[prev, 1]
            bx, by = cur[nxt, 0], cur[nxt, 1]
            vx, vy = cur[i, 0], cur[i, 1]
            mx, my = 0.5 * (ax + bx), 0.5 * (ay + by)
            if _free(circ, rmax, ax, ay, bx, by):
                keep[i] = False
                moved = True
                continue
            for target in range(3):  # towards the midpoint, then along each segment
                tx, ty = (mx, my) if target == 0 else ((bx, by) if target == 1 else (ax, ay))
                lo, hi = 0.0, 1.0
                for _ in range(steps):
                    mid = 0.5 * (lo + hi)
                    px, py = vx + mid * (tx - vx), vy + mid * (ty - vy)
                    # sliding along v→b keeps p→b a piece of it, and a→p likewise for v→a
                    if (target == 2 or _free(circ, rmax, ax, ay, px, py)) and (
                        target == 1 or _free(circ, rmax, px, py, bx, by)
                    ):
                        lo = mid
                    else:
                        hi = mid
                if lo > 0.0:
                    vx, vy = vx + lo * (tx - vx), vy + lo * (ty - vy)
                    cur[i, 0], cur[i, 1] = vx, vy
                    moved = True
            prev = i
        if not moved:
            break
    count = 0
    for i in range(len(cur)):
        count += keep[i]
    out = np.empty((count, 2))
    j = 0
    for i in range(len(cur)):
        if keep[i]:
            out[j, 0], out[j, 1] = cur[i, 0], cur[i, 1]
            j += 1
    return out


@inlined
def _push(keys: FloatArray, vals: IntArray, size: int, key: float, val: int) -> int:
    """Push (key, val) onto the heap of ``size`` entries; the new size."""
    j = size
    while j > 0:
        parent = (j - 1) // 2
        if keys[parent] <= key:
            break
        keys[j], vals[j] = keys[parent], vals[parent]
        j = parent
    keys[j], vals[j] = key, val
    return size + 1


@inlined
def _pop(keys: FloatArray, vals: IntArray, size: int) -> int:
    """Drop the heap's least entry (its root); the new size."""
    size -= 1
    key, val = keys[size], vals[size]
    j = 0
    while True:
        child = 2 * j + 1
        if child >= size:
            break
        if child + 1 < size and keys[child + 1] < keys[child]:
            child += 1
        if keys[child] >= key:
            break
        keys[j], vals[j] = keys[child], vals[child]
        j = child
    keys[j], vals[j] = key, val
    return size


@inlined
def _flood_step(
    circ: FloatArray,
    rmax: float,
    near: IntArray,
    count: IntArray,
    state: NDArray[np.int8],
    seen: NDArray[np.bool_],
    cost: FloatArray,
    queue: IntArray,
    head: int,
    tail: int,
    cols: int,
    rows: int,
    cell: float,
) -> tuple[int, int]:
    """One step of the search from E's side (:func:`grid_path`, breadth first, so that it
    stays round E, where A* arrives): take the next cell, queue the unseen cells that could
    step onto it, each move tested as A* would test it (from the cell nearer S); the new
    (head, tail) of the queue, or head −1 once it meets a cell that A* has reached (S joins
    it, or a path from S does): then A* will reach E too."""
    w = queue[head]
    head += 1
    wi, wj = w // rows, w % rows
    for di in range(-1, 2):
        for dj in range(-1, 2):
            i, j = wi + di, wj + dj
            if (di == 0 and dj == 0) or not (0 <= i < cols and 0 <= j < rows):
                continue
            x = i * rows + j
            if seen[x] or state[x] == 0:
                continue
            if (state[x] < 2 or state[w] < 2) and not _move_free(
                circ, rmax, near, count, x, w, (i + 0.5) * cell, (j + 0.5) * cell,
                (wi + 0.5) * cell, (wj + 0.5) * cell,
            ):  # fmt: skip
                continue
            if cost[x] < math.inf:
                return -1, tail
            seen[x] = True
            queue[tail] = x
            tail += 1
    return head, tail


@compiled(f"{_F2}({_F2}, f8, f8, f8, f8, f8, f8, f8, f8, f8, i8)")
def grid_path(
    circ: FloatArray,
    rmax: float,
    sx: float,
    sy: float,
    gx: float,
    gy: float,
    width: float,
    height: float,
    cell: float,
    weight: float,
    flood_every: int,
) -> FloatArray:
    """S, the centres of an A* path over free cells of side ``cell`` [px] in the box
    [0, width] × [0, height], then E; an empty (0, 2) array when the search finds none.

    A move between two cells that lie wholly outside every zone (centre ≥ r + cell/√2 from
    every centre) runs inside them and needs no test; a move to or from a cell whose centre is
    merely outside every zone is tested exactly.  S and E join the cells within ``_REACH``
    cells of theirs by exactly tested segments.  ``weight`` ≥ 1 inflates the Euclidean
    heuristic (weighted A*).

    With ``flood_every`` k ≥ 1, a search from E's side runs beside A*, one step per k of its
    expansions: it collects the cells from which E's cells can be reached, testing each move
    in the direction A* would.  Once it has collected them all without meeting a cell that S
    joins, A* cannot succeed and the search stops (empty); once it meets a cell that A* has
    reached, it stops and A* goes on.  So the answer is A*'s alone, to the bit; only a failure
    costs less when E lies in a small pocket (A* would first search every cell on S's side:
    2.2 against 0.5 ms on a 128² grid of a Fig. 6A frame, k = 8; a search that succeeds
    costs up to 1/k more).  k = 0: A* alone.
    """
    cols = max(int(math.ceil(width / cell)), 1)
    rows = max(int(math.ceil(height / cell)), 1)
    # 2: the whole cell clears every zone; 1: its centre clears them (moves are tested);
    # 0: out (its centre is in a zone, or past the box's far edges)
    state = np.full(cols * rows, 2, dtype=np.int8)
    # the circles (sorted positions) that reach into a cell of state 1, up to _NEAR of them;
    # a count of _NEAR + 1 says "more": its moves are tested against every circle
    near = np.empty((cols * rows, _NEAR), dtype=np.int64)
    count = np.zeros(cols * rows, dtype=np.int64)
    for i in range(cols):
        for j in range(rows):
            if (i + 0.5) * cell > width or (j + 0.5) * cell > height:
                state[i * rows + j] = 0
    reach = cell * _HALF_DIAGONAL + _MARGIN
    for k in range(circ.shape[1]):
        cx, cy, r0 = circ[0, k], circ[1, k], circ[3, k]
        rr = r0 + reach
        i0 = max(int(math.floor((cx - rr) / cell - 0.5)), 0)
        i1 = min(int(math.ceil((cx + rr) / cell - 0.5)), cols - 1)
        j0 = max(int(math.floor((cy - rr) / cell - 0.5)), 0)
        j1 = min(int(math.ceil((cy + rr) / cell - 0.5)), rows - 1)
        for i in range(i0, i1 + 1):
            dx = (i + 0.5) * cell - cx
            for j in range(j0, j1 + 1):
                dy = (j + 0.5) * cell - cy
                d2 = dx * dx + dy * dy
                u = i * rows + j
                if d2 < r0 * r0:
                    state[u] = 0
                elif d2 < rr * rr and state[u] > 0:
                    state[u] = 1
                    if count[u] < _NEAR:
                        near[u, count[u]] = k
                    count[u] = min(count[u] + 1, _NEAR + 1)
    goal = cols * rows  # E's node index
    cost = np.full(goal + 1, math.inf)
    parent = np.full(goal + 1, -1, dtype=np.int64)
    done = np.zeros(goal + 1, dtype=np.bool_)
    last = np.full(goal, math.inf)  # cost of the final step cell → E, where E is visible
    # binary min-heap of (f, node) in two arrays; a node is pushed once per improvement
    # (at most 8 per expansion, plus S's cells and E)
    cap = 9 * (goal + 1) + 2 * (2 * _REACH + 1) ** 2
    keys = np.empty(cap)
    vals = np.empty(cap, dtype=np.int64)
    size = 0
    seen = np.zeros(goal, dtype=np.bool_)  # the search from E's side: its cells, its queue
    queue = np.empty(goal, dtype=np.int64)
    head = tail = 0
    si, sj = int(sx / cell), int(sy / cell)
    ei, ej = int(gx / cell), int(gy / cell)
    for di in range(-_REACH, _REACH + 1):
        for dj in range(-_REACH, _REACH + 1):
            for which in range(2):
                i, j = (si + di, sj + dj) if which == 0 else (ei + di, ej + dj)
                if not (0 <= i < cols and 0 <= j < rows and state[i * rows + j] > 0):
                    continue
                px, py = (i + 0.5) * cell, (j + 0.5) * cell
                u = i * rows + j
                if which == 0:
                    if _free(circ, rmax, sx, sy, px, py):
                        c = math.sqrt((px - sx) ** 2 + (py - sy) ** 2)
                        if c < cost[u]:
                            cost[u] = c
                            h = math.sqrt((px - gx) ** 2 + (py - gy) ** 2)
                            size = _push(keys, vals, size, c + weight * h, u)
                elif _free(circ, rmax, px, py, gx, gy):
                    last[u] = math.sqrt((px - gx) ** 2 + (py - gy) ** 2)
                    if not seen[u]:  # E's cells start the search from E's side
                        seen[u] = True
                        queue[tail] = u
                        tail += 1
    flood = flood_every > 0
    for k in range(tail):  # one of E's cells is one of S's: nothing to find
        flood = flood and cost[queue[k]] == math.inf
    expansions = 0
    while size > 0:
        if flood and expansions % flood_every == 0:
            if head == tail:  # every cell that leads to E is known, and S joins none of them
                return np.empty((0, 2))
            head, tail = _flood_step(
                circ, rmax, near, count, state, seen, cost, queue, head, tail, cols, rows, cell
            )
            flood = head >= 0
        expansions += 1
        u = int(vals[0])
        size = _pop(keys, vals, size)
        if done[u]:
            continue
        done[u] = True
        if u == goal:
            break
        if last[u] < math.inf and cost[u] + last[u] < cost[goal]:
            cost[goal], parent[goal] = cost[u] + last[u], u
            size = _push(keys, vals, size, cost[goal], goal)
        ui, uj = u // rows, u % rows
        for di in range(-1, 2):
            for dj in range(-1, 2):
                i, j = ui + di, uj + dj
                if (di == 0 and dj == 0) or not (0 <= i < cols and 0 <= j < rows):
                    continue
                v = i * rows + j
                if done[v] or state[v] == 0:
                    continue
                if (state[u] < 2 or state[v] < 2) and not _move_free(
                    circ, rmax, near, count, u, v, (ui + 0.5) * cell, (uj + 0.5) * cell,
                    (i + 0.5) * cell, (j + 0.5) * cell,
                ):  # fmt: skip
                    continue
                c = cost[u] + (cell * math.sqrt(2.0) if di != 0 and dj != 0 else cell)
                if c < cost[v]:
                    cost[v], parent[v] = c, u
                    px, py = (i + 0.5) * cell, (j + 0.5) * cell
                    h = math.sqrt((px - gx) ** 2 + (py - gy) ** 2)
                    size = _push(keys, vals, size, c + weight * h, v)
    if not done[goal]:
        return np.empty((0, 2))
    steps, w = 0, int(parent[goal])
    while w >= 0:
        steps += 1
        w = int(parent[w])
    out = np.empty((steps + 2, 2))
    out[0, 0], out[0, 1] = sx, sy
    out[steps + 1, 0], out[steps + 1, 1] = gx, gy
    w, k = int(parent[goal]), steps
    while w >= 0:
        out[k, 0], out[k, 1] = (w // rows + 0.5) * cell, (w % rows + 0.5) * cell
        w = int(parent[w])
        k -= 1
    return out
