"""Microrobot selection by click and frame-to-frame tracking.

The operator's click takes the nearest blob within ``click_radius``.  Each frame the robot is
searched in a window around the α–β prediction (as many camera frames ahead as were dropped
since the last processed one; window and gate widen with √gap).  When it is not there, it is
searched around its last estimate (the coils turned or reversed it) and, while it is missing,
where it was last measured: with the coils at zero a microrobot stops at once (no inertia at
low Reynolds number), so the coasting prediction runs away from it.  A missing measurement
makes the filter coast (re-acquired when the robot reappears), and after ``lost_after``
missed camera frames the state is ``LOST`` (the loop's cue for coils-off).

When the selected robot is a Janus bead (dark half cap
beside a bright half, :mod:`backend.vision.robot_measure`), it is measured from its cap on
the full-resolution gray window instead of the shared mask, so a touching or overlapping
cell neither merges with it nor biases its centre; re-acquisition then also needs a
cap-shaped dark component of the learned area.  A click where the mask holds no blob of the
robot's size (a bead against a vessel wall, merged with it) selects a Janus bead of the known
radius from its cap alone (:meth:`RobotTracker.select_bead`).  The robot's disk is erased from
the obstacle mask, so it is never reported as an obstacle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from backend.vision.config import RobotConfig
from backend.vision.motion import AlphaBeta, WindowVelocity
from backend.vision.robot_measure import JanusModel, cap_candidates, learn
from backend.vision.segment import Blobs
from backend.vision.types import RobotEstimate, RobotState, VisionError


@dataclass(frozen=True, slots=True)
class _Component:
    center: tuple[float, float]
    area: float
    size: tuple[int, int]


def pick_blob(
    blobs: Blobs, click: tuple[float, float], shape: tuple[int, int], radius: float
) -> int:
    """Index of the blob whose centre is nearest ``click`` within ``radius`` [px]."""
    x, y = click
    h, w = shape
    if not (np.isfinite(x) and np.isfinite(y) and 0 <= x < w and 0 <= y < h):
        raise VisionError(f"click ({x:g}, {y:g}) lies outside the {w}x{h} frame")
    if len(blobs) == 0:
        raise VisionError(f"no blob at ({x:g}, {y:g}): nothing was detected in the frame")
    dist = np.hypot(blobs.centers[:, 0] - x, blobs.centers[:, 1] - y)
    best = int(np.argmin(dist))
    if dist[best] > radius:
        raise VisionError(f"no blob within {radius:g} px of ({x:g}, {y:g})")
    return best


class RobotTracker:
    """Tracks the selected microrobot; positions [px], velocities [px/frame]."""

    def __init__(self, cfg: RobotConfig) -> None:
        self.cfg = cfg
        self._filter: AlphaBeta | None = None
        self._window = WindowVelocity(cfg.window)
        self._area = 0.0
        self.radius = 0.0 if cfg.radius is None else cfg.radius  # R [px] for safety radii
        self.missed = 0
        self._measured = False
        self._janus: JanusModel | None = None  # learned cap appearance (Janus beads only)
        self._last_frame = 0  # frame index of the last select/update
        self._seen: NDArray[np.float64] | None = None  # the last measured centre [px]

    @property
    def state(self) -> RobotState:
        if self._filter is None:
            return RobotState.UNSELECTED
        return RobotState.LOST if self.missed >= self.cfg.lost_after else RobotState.TRACKING

    def clear(self) -> None:
        """Forget the robot (state ``UNSELECTED``)."""
        self._filter = None
        self._window.clear()
        self.missed = 0
        self._janus = None

    def select(
        self,
        frame: int,
        gray: NDArray[np.uint8],
        mask: NDArray[np.uint8],
        scale: int,
        at: tuple[float, float],
        extent: float,
    ) -> None:
        """Start tracking the blob centred at ``at`` [px] with box side ``extent`` [px]
        (a blob chosen by :func:`pick_blob`)."""
        half = max(self.cfg.gate, extent) + 4.0
        at_px = np.asarray(at, np.float64)
        comp = self._measure(gray, mask, scale, at_px, half, self.cfg.gate, reference=False)
        if comp is None:
            raise VisionError(f"no blob at ({at[0]:g}, {at[1]:g}) to track")
        self.clear()
        self._area = comp.area
        measured_r = 0.5 * max(comp.size)
        self.radius = measured_r if self.cfg.radius is None else self.cfg.radius
        self._janus = self._learn(gray, comp.center, half + self.radius)
        if self._janus is not None:
            janus = self._measure_janus(
                gray, np.asarray(comp.center), half + self.radius, self.cfg.gate
            )
            comp = janus or comp
        self._track_from(frame, comp.center)

    def select_bead(self, frame: int, gray: NDArray[np.uint8], at: tuple[float, float]) -> bool:
        """Start tracking a Janus bead of the known radius R at ``at`` [px] from its cap in
        the gray image alone, whatever the mask merged it with (a vessel wall, a touching
        cell); False (state unchanged) when R is unknown or no bead is there."""
        if self.cfg.radius is None or self.cfg.radius < 2.0:
            return False
        half = self.cfg.gate + 2.0 * self.cfg.radius
        model = self._learn(gray, at, half)
        if model is None:
            return False
        previous = self._janus
        self._janus = model
        comp = self._measure_janus(gray, np.asarray(at, np.float64), half, self.cfg.gate)
        if comp is None:
            self._janus = previous
            return False
        self.clear()
        self._janus = model
        self.radius = self.cfg.radius
        self._area = comp.area
        self._track_from(frame, comp.center)
        return True

    def update(
        self, frame: int, gray: NDArray[np.uint8], mask: NDArray[np.uint8], scale: int
    ) -> None:
        """Search the window around the prediction and update or coast the filter.

        ``frame`` is the camera frame index: after dropped frames the prediction looks as
        many frames ahead and the gate widens with the gap."""
        if self._filter is None:
            return
        gap = max(1, frame - self._last_frame)
        self._last_frame = frame
        pred = self._filter.predict(gap)
        lost = self.state is RobotState.LOST
        gate = self.cfg.gate * (2.0 if lost else 1.0) * math.sqrt(gap)
        half = gate + 2.0 * max(self.radius, 4.0)
        comp = self._search(gray, mask, scale, pred, half, gate)
        if comp is None and not lost:  # a commanded turn or reversal: not where it was heading
            comp = self._search(gray, mask, scale, self._filter.x, half, gate)
        seen, stopped = self._seen, False
        if comp is None and self.missed > 0 and seen is not None and _apart(pred, seen):
            comp = self._search(gray, mask, scale, seen, half, gate)  # stopped where last seen
            stopped = comp is not None
        if comp is None:
            if not lost:  # coast while the loss is short; once lost, hold the last estimate
                self._filter.coast(gap)
            self.missed += gap
            self._measured = False
            return
        if stopped or self.missed >= self.cfg.lost_after:  # the coasted motion was wrong
            self._track_from(frame, comp.center)
            return
        self._filter.update(comp.center, gap)
        self._window.add(frame, comp.center)
        self._seen = np.asarray(comp.center, np.float64)
        self.missed = 0
        self._measured = True

    def _track_from(self, frame: int, center: tuple[float, float]) -> None:
        """(Re)start the filter and the velocity window at a measured ``center`` [px]."""
        self._filter = AlphaBeta(center, self.cfg.alpha, self.cfg.beta)
        self._window.clear()
        self._window.add(frame, center)
        self._last_frame = frame
        self._seen = np.asarray(center, np.float64)
        self.missed = 0
        self._measured = True

    def _search(
        self,
        gray: NDArray[np.uint8],
        mask: NDArray[np.uint8],
        scale: int,
        around: NDArray[np.float64],
        half: float,
        gate: float,
    ) -> _Component | None:
        """The robot nearest ``around`` [px] within ``gate`` [px], by its cap or in the mask."""
        if self._janus is not None:
            return self._measure_janus(gray, around, half, gate)
        return self._measure(gray, mask, scale, around, half, gate, reference=True)

    def erase(self, mask: NDArray[np.uint8], scale: int) -> None:
        """Zero the robot's disk (R + margin) in the obstacle ``mask`` (in place)."""
        if self._filter is None or self.state is RobotState.LOST:
            return
        cx, cy = self._filter.x
        r = (self.radius + self.cfg.erase_margin) / scale
        centre = (
            round(((cx - (scale - 1) / 2) / scale) * 16),
            round(((cy - (scale - 1) / 2) / scale) * 16),
        )
        cv2.circle(mask, centre, round(r * 16), 0, cv2.FILLED, cv2.LINE_8, 4)

    def estimate(self) -> RobotEstimate:
        if self._filter is None:
            return RobotEstimate(RobotState.UNSELECTED)
        wv = self._window.velocity()
        return RobotEstimate(
            state=self.state,
            position=(float(self._filter.x[0]), float(self._filter.x[1])),
            velocity=(float(self._filter.v[0]), float(self._filter.v[1])),
            window_velocity=wv,
            window_speed=float(np.hypot(*wv)),
            radius=self.radius,
            measured=self._measured,
            missed=self.missed,
        )

    def _learn(
        self, gray: NDArray[np.uint8], near: tuple[float, float], half: float
    ) -> JanusModel | None:
        """The cap model when the selected robot is a Janus bead (else None)."""
        if self.radius < 2.0:
            return None
        win = _window(gray, np.asarray(near, np.float64), half)
        if win is None:
            return None
        roi, origin = win
        model = learn(roi, origin, near, self.radius)
        if model is not None and self.cfg.dark_threshold is not None:
            model = JanusModel(float(self.cfg.dark_threshold), model.area, model.radius)
        return model

    def _measure_janus(
        self, gray: NDArray[np.uint8], around: NDArray[np.float64], half: float, gate: float
    ) -> _Component | None:
        """The cap nearest ``around`` within ``gate`` [px] whose area matches the learned one."""
        assert self._janus is not None
        win = _window(gray, around, half)
        if win is None:
            return None
        roi, origin = win
        ratio, model = self.cfg.area_ratio, self._janus
        area_range = (model.area / ratio, model.area * ratio)
        cands = cap_candidates(roi, origin, model.threshold, model.radius, area_range)
        best: _Component | None = None
        best_d = gate
        for c in cands:
            d = float(np.hypot(c.center[0] - around[0], c.center[1] - around[1]))
            if d <= best_d:
                side = round(2.0 * model.radius)
                best, best_d = _Component(c.center, c.area, (side, side)), d
        return best

    def _measure(
        self,
        gray: NDArray[np.uint8],
        mask: NDArray[np.uint8],
        scale: int,
        around: NDArray[np.float64],
        half: float,
        gate: float,
        reference: bool,
    ) -> _Component | None:
        """The blob nearest ``around`` within ``gate`` [px] (of the learned area when
        ``reference``), searched in the window ``around`` ± ``half`` [px]."""
        use_gray = self.cfg.dark_threshold is not None
        s = 1 if use_gray else scale
        h, w = gray.shape
        x0, y0 = int(max(0, (around[0] - half) // s)), int(max(0, (around[1] - half) // s))
        x1, y1 = (
            int(min(w // s, (around[0] + half) // s + 1)),
            int(min(h // s, (around[1] + half) // s + 1)),
        )
        if x1 <= x0 or y1 <= y0:
            return None
        if self.cfg.dark_threshold is not None:
            roi = (gray[y0:y1, x0:x1] < self.cfg.dark_threshold).astype(np.uint8)
        else:
            roi = mask[y0:y1, x0:x1]
        n, _, stats, _ = cv2.connectedComponentsWithStats(roi, connectivity=8)
        if n <= 1:
            return None
        st = stats[1:].astype(np.float64)
        cx = (x0 + st[:, 0]) * s + (st[:, 2] * s - 1) / 2.0
        cy = (y0 + st[:, 1]) * s + (st[:, 3] * s - 1) / 2.0
        area = st[:, 4] * s * s
        dist = np.hypot(cx - around[0], cy - around[1])
        ok = dist <= gate
        if reference:
            ratio = self.cfg.area_ratio
            ok &= (area <= self._area * ratio) & (area >= self._area / ratio)
        if not ok.any():
            return None
        i = int(np.argmin(np.where(ok, dist, np.inf)))
        size = (int(st[i, 2]) * s, int(st[i, 3]) * s)
        return _Component((float(cx[i]), float(cy[i])), float(area[i]), size)


def _apart(a: NDArray[np.float64], b: NDArray[np.float64]) -> bool:
    return float(np.hypot(*(a - b))) > 1.0


def _window(
    gray: NDArray[np.uint8], around: NDArray[np.float64], half: float
) -> tuple[NDArray[np.uint8], tuple[int, int]] | None:
    """The full-resolution window ``around`` ± ``half`` [px] and its top-left corner."""
    h, w = gray.shape
    x0, y0 = max(0, int(around[0] - half)), max(0, int(around[1] - half))
    x1, y1 = min(w, int(around[0] + half) + 1), min(h, int(around[1] + half) + 1)
    if x1 - x0 < 3 or y1 - y0 < 3:
        return None
    return gray[y0:y1, x0:x1], (x0, y0)
