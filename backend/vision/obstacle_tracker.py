"""Obstacle association across frames: Hungarian assignment with gating (scipy).

Tracks keep stable ids, so per-obstacle inflation δ_i sticks to a moving cell.  A track's
velocity [px/frame] is the least-squares slope over its last ``window`` clean samples; a
sample far off the prediction (a bounce) restarts the fit from the track's last sample
(``TrackConfig.manoeuvre_px``), so the velocity follows a bounce within a frame or two
instead of half a window.
A detection whose box diagonal jumps away from the track's size (partial occlusion, a merge
with a neighbour, the robot's disk erased from it) keeps the id but the track coasts on its
prediction; an unmatched track whose prediction lies inside another detection is occluded
and coasts for up to ``max_occluded`` frames.  A track predicted outside the frame dies at
once (deaths at the edge); edge-touching samples are kept out of the velocity fit while the
cell is only partly visible (births at the edge); other unmatched detections are births.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment

from backend.vision.config import TrackConfig
from backend.vision.motion import WindowVelocity
from backend.vision.segment import Blobs

_FAR = 1e9


@dataclass(slots=True)
class _Track:
    id: int
    pos: tuple[float, float]
    frame: int
    window: WindowVelocity
    size: float  # reference box diagonal [px]
    interior: bool
    v: tuple[float, float] = (0.0, 0.0)
    missed: int = 0
    occluded: int = 0
    odd: int = 0  # consecutive size-inconsistent samples
    resid2: float = 0.0  # running mean square of the prediction residual [px²]

    def predict(self, frame: int) -> tuple[float, float]:
        dt = frame - self.frame
        return (self.pos[0] + self.v[0] * dt, self.pos[1] + self.v[1] * dt)

    def coast(self, frame: int) -> None:
        self.pos = self.predict(frame)
        self.frame = frame


@dataclass(frozen=True, slots=True)
class Assignment:
    """Per-detection track ids (N,) and velocities (N, 2) [px/frame]."""

    ids: NDArray[np.int64]
    velocities: NDArray[np.float64]


@dataclass(slots=True)
class ObstacleTracker:
    """Multi-obstacle tracker; call :meth:`update` once per frame."""

    cfg: TrackConfig
    tracks: dict[int, _Track] = field(default_factory=dict)
    next_id: int = 1

    def update(self, frame: int, blobs: Blobs, shape: tuple[int, int]) -> Assignment:
        n = len(blobs)
        ids = np.full(n, -1, np.int64)
        tracks = list(self.tracks.values())
        preds = np.array([t.predict(frame) for t in tracks], dtype=np.float64).reshape(-1, 2)
        diam = blobs.diameters
        matched: set[int] = set()
        if n and tracks:
            cost = self._cost(blobs.centers, preds, tracks)
            for r, c in zip(*linear_sum_assignment(cost), strict=True):
                if cost[r, c] < _FAR:
                    track = tracks[int(c)]
                    ids[r] = track.id
                    self._observe(track, frame, blobs.centers[r], bool(blobs.border[r]), diam[r])
                    matched.add(track.id)
        self._unmatched(frame, blobs, preds, tracks, matched, shape)
        for i in np.flatnonzero(ids < 0):
            ids[i] = self._birth(frame, blobs.centers[i], bool(blobs.border[i]), float(diam[i]))
        vel = np.array([self.tracks[int(k)].v for k in ids], dtype=np.float64).reshape(-1, 2)
        return Assignment(ids, vel)

    def _cost(
        self, det: NDArray[np.float64], preds: NDArray[np.float64], tracks: list[_Track]
    ) -> NDArray[np.float64]:
        """Distance [px] from each detection to each prediction; gated pairs cost _FAR."""
        dist = np.hypot(det[:, None, 0] - preds[None, :, 0], det[:, None, 1] - preds[None, :, 1])
        slack = np.array([1.0 + 0.5 * (t.missed + t.occluded) for t in tracks])
        return np.where(dist <= self.cfg.gate * slack[None, :], dist, _FAR)

    def _observe(
        self, track: _Track, frame: int, c: NDArray[np.float64], border: bool, d: float
    ) -> None:
        track.missed = track.occluded = 0
        point = (float(c[0]), float(c[1]))
        if border:  # partly outside the frame: biased centre, keep it out of the fit
            if not track.interior:
                track.window.add(frame, point)
                track.v = track.window.velocity()
                track.size = d
            track.pos, track.frame = point, frame
            return
        if not track.interior:  # fully inside for the first time: restart the fit
            track.interior, track.size, track.odd = True, d, 0
            track.window.clear()
        elif abs(d / track.size - 1.0) > self.cfg.size_tolerance:
            track.odd += 1
            if track.odd <= self.cfg.max_odd:
                track.coast(frame)
                return
            track.window.clear()  # a lasting change of shape: accept it
            track.size = d
        track.odd = 0
        track.size = 0.8 * track.size + 0.2 * d
        self._check_manoeuvre(track, frame, point)
        track.window.add(frame, point)
        track.v = track.window.velocity()
        track.pos, track.frame = point, frame

    def _check_manoeuvre(self, track: _Track, frame: int, point: tuple[float, float]) -> None:
        """Restart the velocity fit when ``point`` is off the prediction (see TrackConfig)."""
        gate_px = self.cfg.manoeuvre_px
        if gate_px is None or len(track.window) < 2:
            return
        px, py = track.predict(frame)
        resid = float(np.hypot(point[0] - px, point[1] - py))
        if resid > max(gate_px, self.cfg.manoeuvre_sigmas * float(np.sqrt(track.resid2))):
            track.window.restart()
        else:
            track.resid2 = 0.9 * track.resid2 + 0.1 * resid * resid

    def _unmatched(
        self,
        frame: int,
        blobs: Blobs,
        preds: NDArray[np.float64],
        tracks: list[_Track],
        matched: set[int],
        shape: tuple[int, int],
    ) -> None:
        h, w = shape
        m = self.cfg.edge_margin
        box = blobs.bbox.astype(np.float64)
        for j, t in enumerate(tracks):
            if t.id in matched:
                continue
            px, py = preds[j]
            if not (-m <= px <= w - 1 + m and -m <= py <= h - 1 + m):
                del self.tracks[t.id]  # left the frame
                continue
            pad = 0.5 * t.size
            hidden = (
                (box[:, 0] - pad <= px)
                & (px <= box[:, 0] + box[:, 2] + pad)
                & (box[:, 1] - pad <= py)
                & (py <= box[:, 1] + box[:, 3] + pad)
            ).any()
            if hidden:
                t.occluded += 1
                t.coast(frame)
                if t.occluded > self.cfg.max_occluded:
                    del self.tracks[t.id]
            else:
                t.missed += 1
                if t.missed > self.cfg.max_missed:
                    del self.tracks[t.id]

    def _birth(self, frame: int, c: NDArray[np.float64], border: bool, d: float) -> int:
        tid = self.next_id
        self.next_id += 1
        window = WindowVelocity(self.cfg.window)
        point = (float(c[0]), float(c[1]))
        window.add(frame, point)
        self.tracks[tid] = _Track(tid, point, frame, window, d, not border)
        return tid
