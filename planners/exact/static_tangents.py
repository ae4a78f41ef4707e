"""A table of the free bitangents among static zones, kept across plans (issue 15 item 5).

In a vessel scene most safety zones are wall cells that never move, and most of a build's
cost is the bitangents between them and their segment test
(:func:`planners.exact.visibility.build_graph`).  :class:`StaticTangents` learns from the
sequence of problems it sees which circles are static and keeps, for a set P of static
circles, every bitangent of two circles of P whose segment clears every circle of P (the
exact test of :class:`planners.exact.visibility.SegmentTest`), with its end points.  A build
then computes only the tangents of S, E and the pairs with a circle outside P, and tests the
table's bitangents among its own circles against its circles outside P and the box only
(:class:`planners.exact.visibility.KnownTangents`).

*Static.*  A circle is its row (x, y, r) to the bit.  ``cur`` is the latest problem's set of
rows and ``prev`` the most recent different one: the static circles of a problem are those
also in ``prev``, so that a second problem of one frame (AGP's stretch, then its whole leg:
:func:`planners.agp.agp2d._repair_with_optimal`) does not take the moving ones for static.
The first problem has none (the build is today's).

*Exactness.*  A table bitangent is valid only against the circles it was tested against, so
every circle of P must be in the problem: a circle of P that is not (it moved, shrank or
vanished) empties the table.  A build over a subset C of the circles (the focal ellipse of a
bound L, :func:`planners.exact.optimal._shortest`) loses the table's bitangents that a circle
of P outside C blocks, so its graph G' is a subgraph of today's G; but such circles cannot
reach the ellipse, so every edge inside it is in G', and G' has a path of length ≤ L exactly
when G has, of the same length.  At the unbounded last bound C holds every circle and
G' = G.  Only ties between equal paths (and the graph's size) can differ from a build
without the table.

Lengths [px], angles [rad].
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from planners.exact.visibility import (
    _CULL_DEPTH,
    KnownTangents,
    SegmentTest,
    _blockers,
    _candidates,
    _free_tangents,
    near_pairs,
)
from planners.jit import AVAILABLE
from planners.types import FloatArray, TerminationCondition

#: at most this many new circle pairs are added to the table between two checks of the
#: caller's deadline (≈ 4 candidate bitangents a pair)
CHUNK_PAIRS = 4096
_ROW = 24  # bytes of one (x, y, r) row of float64


def _keys(centers: FloatArray, radii: FloatArray) -> list[bytes]:
    """The circles' identities: the bytes of their rows (x, y, r)."""
    rows = np.empty((len(radii), 3), dtype=np.float64)
    rows[:, :2] = centers
    rows[:, 2] = radii
    raw = rows.tobytes()
    return [raw[k : k + _ROW] for k in range(0, len(raw), _ROW)]


class StaticTangents:
    """The free bitangents among the static circles seen so far (module docstring).

    Mutable: one per planner, fed every problem of that planner in order (:meth:`observe`),
    then asked for each build's :class:`planners.exact.visibility.KnownTangents`
    (:meth:`given`).  ``compiled`` as in :func:`planners.exact.visibility.build_graph`.
    """

    def __init__(self, compiled: bool = AVAILABLE) -> None:
        self.compiled = compiled
        self._cur: frozenset[bytes] = frozenset()
        self._prev: frozenset[bytes] = frozenset()
        self._static: frozenset[bytes] = frozenset()
        self.resets = 0  # tables emptied because a circle of P left the problem
        self._reset()

    def _reset(self) -> None:
        self._ids: dict[bytes, int] = {}
        self._c = np.zeros((0, 2))
        self._r = np.zeros(0)
        self._ca = np.zeros(0, dtype=np.int64)  # table ids
        self._cb = np.zeros(0, dtype=np.int64)
        self._ta = np.zeros(0)
        self._tb = np.zeros(0)
        self._pa = np.zeros((0, 2))
        self._pb = np.zeros((0, 2))

    @property
    def circles(self) -> int:
        """|P|: the static circles the table holds."""
        return len(self._ids)

    @property
    def tangents(self) -> int:
        """The free bitangents the table holds."""
        return len(self._ca)

    def held(self, centers: FloatArray, radii: FloatArray) -> NDArray[np.bool_]:
        """Which of these circles (N,) the table holds (are in P)."""
        return np.array([k in self._ids for k in _keys(centers, radii)], dtype=np.bool_)

    def observe(self, centers: FloatArray, radii: FloatArray) -> None:
        """Take a new problem's circles: learn which are static, and empty the table when one
        of its circles is not among them."""
        rows = frozenset(_keys(centers, radii))
        if rows != self._cur:
            self._prev, self._cur = self._cur, rows
        self._static = rows & self._prev
        if self._ids and not rows.issuperset(self._ids):
            self.resets += 1
            self._reset()

    def given(
        self, centers: FloatArray, radii: FloatArray, stop: TerminationCondition | None = None
    ) -> KnownTangents | None:
        """The table's bitangents among a build's circles (a subset of the last observed
        problem's), after adding the build's static circles to the table (checking ``stop``
        between chunks of :data:`CHUNK_PAIRS` pairs; what is added stays); None when fewer
        than two of the build's circles are in the table (build as without one)."""
        keys = _keys(centers, radii)
        seen: dict[bytes, int] = {}
        for k in keys:
            seen[k] = seen.get(k, 0) + 1
        once = [seen[k] == 1 for k in keys]  # a repeated row is left to the build
        static, ids = self._static, self._ids
        new = [q for q, k in enumerate(keys) if once[q] and k in static and k not in ids]
        if new:
            self._extend(centers[new], radii[new], [keys[q] for q in new], stop)
        tid = np.array(
            [ids.get(k, -1) if ok else -1 for k, ok in zip(keys, once, strict=True)], dtype=np.int64
        )
        known = tid >= 0
        if int(known.sum()) < 2:
            return None
        where = np.full(len(self._ids), -1, dtype=np.int64)
        where[tid[known]] = np.flatnonzero(known)
        ca, cb = where[self._ca], where[self._cb]
        sel = (ca >= 0) & (cb >= 0)
        return KnownTangents(
            known, ca[sel], self._ta[sel], cb[sel], self._tb[sel], self._pa[sel], self._pb[sel]
        )

    def _extend(
        self,
        centers: FloatArray,
        radii: FloatArray,
        keys: list[bytes],
        stop: TerminationCondition | None,
    ) -> None:
        """Add circles Q to P in chunks: the bitangents of the pairs Q×P and Q×Q that clear
        P ∪ Q join the table, and its old ones that a circle of Q blocks leave it."""
        q = 0
        while q < len(keys):
            if stop is not None and stop.expired():
                return
            m = len(self._ids)
            k = 1
            while q + k < len(keys) and (k + 1) * m + (k + 1) * k // 2 <= CHUNK_PAIRS:
                k += 1
            if not self._add(centers[q : q + k], radii[q : q + k], keys[q : q + k], stop):
                return
            q += k

    def _add(
        self,
        centers: FloatArray,
        radii: FloatArray,
        keys: list[bytes],
        stop: TerminationCondition | None,
    ) -> bool:
        """Add one chunk of circles to P; False (the table unchanged) when ``stop`` expires."""
        m = len(self._ids)
        c = np.vstack([self._c, centers])
        r = np.concatenate([self._r, radii])
        old = np.zeros(len(r), dtype=np.bool_)
        old[:m] = True
        origin = np.zeros(2)
        ca, ta, cb, tb = _candidates(origin, origin, c, r, self.compiled, old)
        skip = 4 * len(r)  # S's and E's tangents come first
        ca, ta, cb, tb = ca[skip:], ta[skip:], cb[skip:], tb[skip:]
        # the build's cull (implied by the segment test, so the same survivors) saves the
        # segment test of most bitangents among overlapping wall cells
        inner = _blockers(r, np.full(len(r), -_CULL_DEPTH), near_pairs(c, r, 0.0))
        test = SegmentTest(c, r, self.compiled)
        free = _free_tangents((ca, ta, cb, tb), origin, origin, inner, None, test, stop)
        if free is None:
            return False
        still = SegmentTest(centers, radii, self.compiled).free_until(self._pa, self._pb, stop)
        if still is None:
            return False
        ca, ta, cb, tb, pa, pb = free
        self._ca = np.concatenate([self._ca[still], ca])
        self._cb = np.concatenate([self._cb[still], cb])
        self._ta = np.concatenate([self._ta[still], ta])
        self._tb = np.concatenate([self._tb[still], tb])
        self._pa = np.vstack([self._pa[still], pa.reshape(-1, 2)])
        self._pb = np.vstack([self._pb[still], pb.reshape(-1, 2)])
        self._c, self._r = c, r
        for k in keys:
            self._ids[k] = len(self._ids)
        return True
