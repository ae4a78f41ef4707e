"""Shortening a valid 2D path: line-of-sight shortcuts and a taut string in its homotopy class.

The taut string is the shortest path that keeps every safety circle on the same side as the
given path.  It is a chain of tangent segments and arcs around an ordered list of circles
(each with the side the path passes it on).  The chain starts empty (the straight line) and
grows by the circles that block it; a circle whose arc would sweep backwards (> π) is not
touched by the taut string and leaves the chain.  Arcs are sampled on a circumscribed
polygon, so no chord enters its circle.  Everything is in [px].
"""

from __future__ import annotations

import math

import numpy as np

from planners.agp.tangents import arc_points, circle_tangent, point_tangent
from planners.geometry import CLEARANCE_TOL, segment_clearances, segment_distances, segments_blocked
from planners.types import FloatArray

_MAX_ROUNDS = 60


def shortcut(nodes: FloatArray, centers: FloatArray, radii: FloatArray) -> FloatArray:
    """Greedy line-of-sight shortcut: from each kept node jump to the farthest visible one."""
    out = [0]
    i = 0
    while i < len(nodes) - 1:
        later = nodes[i + 1 :]
        starts = np.repeat(nodes[i : i + 1], len(later), axis=0)
        free = np.logical_not(segments_blocked(starts, later, centers, radii))
        i = i + 1 + int(np.flatnonzero(free)[-1]) if free.any() else i + 1
        out.append(i)
    return nodes[out]


def path_sides(nodes: FloatArray, centers: FloatArray) -> tuple[FloatArray, np.ndarray]:
    """Arc-length position of each centre's closest path point and its side (+1 left)."""
    a, b = nodes[:-1], nodes[1:]
    dist = segment_distances(a, b, centers)  # (K, N)
    k = np.argmin(dist, axis=0)
    ab = b[k] - a[k]
    ac = centers - a[k]
    den = np.maximum(np.einsum("nd,nd->n", ab, ab), 1e-300)
    t = np.clip(np.einsum("nd,nd->n", ac, ab) / den, 0.0, 1.0)
    seg_len = np.linalg.norm(b - a, axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg_len)])
    position = cum[k] + t * seg_len[k]
    side = np.where(ab[:, 0] * ac[:, 1] - ab[:, 1] * ac[:, 0] >= 0.0, 1, -1)
    return position, side


def taut_path(
    nodes: FloatArray, centers: FloatArray, radii: FloatArray, max_step: float
) -> FloatArray | None:
    """Taut string S→E in the homotopy class of the valid polyline ``nodes``; None if stuck."""
    if len(centers) == 0:
        return nodes[[0, -1]]
    position, side = path_sides(nodes, centers)
    return _pull(nodes[0], nodes[-1], centers, radii, max_step, position, side, greedy=False)


def greedy_taut_path(
    s: FloatArray,
    e: FloatArray,
    centers: FloatArray,
    radii: FloatArray,
    max_step: float,
    forced: dict[int, int] | None = None,
) -> tuple[FloatArray | None, np.ndarray]:
    """Taut string that passes each blocking circle on the side of its centre's offset.

    A circle first met by segment a→b is kept on the side where its centre lies relative
    to a→b (the locally shorter way round) unless ``forced`` fixes its side; the chain is
    ordered by projection on S→E.  Returns the polyline (or None) and the sides used.
    """
    d = e - s
    position = (centers - s) @ d / max(float(d @ d), 1e-300)
    side = np.zeros(len(centers), dtype=np.int64)
    for i, sd in (forced or {}).items():
        side[i] = sd
    return _pull(s, e, centers, radii, max_step, position, side, greedy=True), side


def _pull(
    s: FloatArray,
    e: FloatArray,
    centers: FloatArray,
    radii: FloatArray,
    max_step: float,
    position: FloatArray,
    side: np.ndarray,
    *,
    greedy: bool,
) -> FloatArray | None:
    chain: list[int] = []
    flipped: set[int] = set()
    for _ in range(_MAX_ROUNDS):
        poly, bad = _chain_polyline(s, e, chain, centers, radii, side, max_step)
        if poly is None and bad < 0 and greedy and ~bad not in flipped:
            flipped.add(~bad)  # no tangent between circles on opposite sides: same side
            side[~bad] = -side[~bad]
            continue
        if poly is None:
            chain = [c for c in chain if c not in (bad, ~bad)]
            continue
        clear = segment_clearances(poly, centers, radii)
        if clear.min() >= -CLEARANCE_TOL:
            return poly
        worst = _blockers(poly, clear, centers, radii, side if greedy else None)
        new = [int(i) for i in worst if int(i) not in chain]
        if not new:
            return None
        chain = sorted(chain + new, key=lambda i: float(position[i]))
    return None


def _blockers(
    poly: FloatArray,
    clear: FloatArray,
    centers: FloatArray,
    radii: FloatArray,
    side: np.ndarray | None,
) -> np.ndarray:
    """Indices of the circles entered by the blocked segments of ``poly``.

    With ``side`` given (greedy mode), unassigned sides are set from the first blocked
    segment that enters the circle.
    """
    bad = np.flatnonzero(clear < -CLEARANCE_TOL)
    d = segment_distances(poly[bad], poly[bad + 1], centers) - radii[None, :]
    hit = d < -CLEARANCE_TOL
    idx = np.unique(np.flatnonzero(hit.any(axis=0)))
    if side is not None:
        for i in idx[side[idx] == 0]:
            k = bad[int(np.argmax(hit[:, i]))]
            ab, ac = poly[k + 1] - poly[k], centers[i] - poly[k]
            side[i] = 1 if ab[0] * ac[1] - ab[1] * ac[0] >= 0.0 else -1
    return idx


def _chain_polyline(
    s: FloatArray,
    e: FloatArray,
    chain: list[int],
    centers: FloatArray,
    radii: FloatArray,
    side: np.ndarray,
    max_step: float,
) -> tuple[FloatArray | None, int]:
    """Tangent–arc polyline around ``chain``.

    (None, i) if circle i sweeps backwards and must leave the chain; (None, ~i) if no
    tangent reaches circle i.
    """
    if not chain:
        return np.vstack([s, e]), -1
    tangents: list[tuple[FloatArray, FloatArray]] = []
    for k in range(len(chain) + 1):
        seg = _tangent(s, e, chain, k, centers, radii, side)
        if seg is None:
            return None, ~chain[min(k, len(chain) - 1)]  # ~i: no tangent
        tangents.append(seg)
    parts = [s[None, :]]
    for k, i in enumerate(chain):
        pts, sweep = arc_points(
            centers[i], float(radii[i]), int(side[i]), tangents[k][1], tangents[k + 1][0], max_step
        )
        if sweep > math.pi:
            return None, i
        parts.append(pts)
    parts.append(e[None, :])
    poly = np.vstack(parts)
    keep = np.concatenate([[True], np.linalg.norm(np.diff(poly, axis=0), axis=1) > 1e-9])
    return poly[keep], -1


def _tangent(
    s: FloatArray,
    e: FloatArray,
    chain: list[int],
    k: int,
    centers: FloatArray,
    radii: FloatArray,
    side: np.ndarray,
) -> tuple[FloatArray, FloatArray] | None:
    """Segment k of the chain: S→circle, circle→circle or circle→E."""
    if k == 0:
        i = chain[0]
        t = point_tangent(s, centers[i], float(radii[i]), int(side[i]))
        return None if t is None else (s, t)
    if k == len(chain):
        i = chain[-1]
        t = point_tangent(e, centers[i], float(radii[i]), -int(side[i]))
        return None if t is None else (t, e)
    i, j = chain[k - 1], chain[k]
    return circle_tangent(
        centers[i], float(radii[i]), int(side[i]), centers[j], float(radii[j]), int(side[j])
    )
