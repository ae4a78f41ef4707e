"""Detection figures of ``parkour sim --mode pipeline`` against the simulator's truth (the
hard-camera suite, issue #14 item 3).

Per delivered frame, :func:`score_frame` compares the pipeline's report (its telemetry) with
the snapshot that frame was rendered from:

* the robot is *found* when it is tracked within one robot radius R of its true centre; its
  error [px] is taken on every tracked frame, against the rendered snapshot and, as ``lag``,
  against the world at the time the loop acts on it (the two differ by the latency);
* cells are matched one to one (Hungarian, on centre distance): a detection matches a cell
  within ½·r of its centre, or within r for a cell cut by the image border.  *Recall* counts the
  cells wholly inside the frame that were matched, *precision* the detections that matched any
  cell.  Touching cells seen as one blob therefore lower both, though its safety zone covers
  them.  Detections larger than ``WALL_FACTOR`` × the largest cell (½·d, so vessel walls) are
  not cells and are left out.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment

from backend.telemetry import FrameTelemetry
from backend.vision.types import RobotState
from hardware.sim.world import WorldSnapshot

__all__ = [
    "DetectionSummary",
    "DetectionTally",
    "FrameDetection",
    "Matches",
    "inside_frame",
    "match",
    "score_frame",
]

WALL_FACTOR = 3.0
_FAR = 1e9


@dataclass(frozen=True, slots=True)
class FrameDetection:
    """One frame's detection against the truth; errors [px], None while the robot is untracked."""

    robot_found: bool
    robot_error: float | None
    lag_error: float | None
    cells: int  # cells wholly inside the frame
    recalled: int  # of those, matched
    detections: int
    true_detections: int  # detections matched to any cell
    cell_errors: tuple[float, ...] = ()  # centre error of each matched detection [px]


@dataclass(frozen=True, slots=True)
class DetectionSummary:
    """Pooled detection figures: rates in 0..1, errors [px] (None without a tracked frame)."""

    frames: int
    robot_found_rate: float
    robot_error_p50: float | None
    robot_error_p95: float | None
    lag_error_p50: float | None
    obstacle_recall: float
    obstacle_precision: float
    cell_error_p50: float | None


@dataclass(slots=True)
class DetectionTally:
    """Accumulates :class:`FrameDetection` s of one or many runs."""

    frames: int = 0
    found: int = 0
    cells: int = 0
    recalled: int = 0
    detections: int = 0
    true_detections: int = 0
    robot_errors: list[float] = field(default_factory=list)
    lag_errors: list[float] = field(default_factory=list)
    cell_errors: list[float] = field(default_factory=list)

    def add(self, d: FrameDetection) -> None:
        self.frames += 1
        self.found += d.robot_found
        self.cells += d.cells
        self.recalled += d.recalled
        self.detections += d.detections
        self.true_detections += d.true_detections
        if d.robot_error is not None and d.lag_error is not None:
            self.robot_errors.append(d.robot_error)
            self.lag_errors.append(d.lag_error)
        self.cell_errors.extend(d.cell_errors)

    @classmethod
    def pooled(cls, tallies: Iterable[DetectionTally]) -> DetectionTally:
        out = cls()
        for t in tallies:
            out.frames += t.frames
            out.found += t.found
            out.cells += t.cells
            out.recalled += t.recalled
            out.detections += t.detections
            out.true_detections += t.true_detections
            out.robot_errors += t.robot_errors
            out.lag_errors += t.lag_errors
            out.cell_errors += t.cell_errors
        return out

    def summary(self) -> DetectionSummary:
        return DetectionSummary(
            frames=self.frames,
            robot_found_rate=self.found / self.frames if self.frames else 0.0,
            robot_error_p50=_pct(self.robot_errors, 50),
            robot_error_p95=_pct(self.robot_errors, 95),
            lag_error_p50=_pct(self.lag_errors, 50),
            obstacle_recall=self.recalled / self.cells if self.cells else 0.0,
            obstacle_precision=self.true_detections / self.detections if self.detections else 0.0,
            cell_error_p50=_pct(self.cell_errors, 50),
        )


def _pct(values: list[float], q: float) -> float | None:
    return round(float(np.percentile(values, q)), 3) if values else None


@dataclass(frozen=True, slots=True)
class Matches:
    """Detections matched one to one to true cells: detection rows, cell columns, and the
    centre distance of each pair [px]."""

    rows: NDArray[np.int64]
    cols: NDArray[np.int64]
    distance: NDArray[np.float64]


def inside_frame(
    centres: NDArray[np.float64], radii: NDArray[np.float64], size: tuple[float, float]
) -> NDArray[np.bool_]:
    """Which cells (centres (N, 2), radii (N,)) lie wholly inside a frame of ``size`` (W, H),
    all [px]: the cells recall counts."""
    w, h = size
    x, y = centres[:, 0], centres[:, 1]
    return (x >= radii) & (x <= w - radii) & (y >= radii) & (y <= h - radii)


def match(
    det: NDArray[np.float64],
    centres: NDArray[np.float64],
    radii: NDArray[np.float64],
    size: tuple[float, float],
) -> Matches:
    """Match detected centres (M, 2) to true cells (centres (N, 2), radii (N,), in a frame of
    ``size`` (W, H), all [px]) one to one on centre distance (Hungarian): a pair counts within
    ½·r of a cell wholly inside the frame, within r of one cut by the border; cells wholly
    outside are never matched."""
    w, h = size
    x, y = centres[:, 0], centres[:, 1]
    visible = (x > -radii) & (x < w + radii) & (y > -radii) & (y < h + radii)
    inside = inside_frame(centres, radii, size)
    cols = np.flatnonzero(visible)
    none = Matches(np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0))
    if len(det) == 0 or len(cols) == 0:
        return none
    dist = np.hypot(*(det[:, None, :] - centres[None, cols, :]).transpose(2, 0, 1))
    gate = np.where(inside[cols], 0.5, 1.0) * radii[cols]
    cost = np.where(dist <= gate[None, :], dist, _FAR)
    rows, picked = linear_sum_assignment(cost)
    ok = cost[rows, picked] < _FAR
    rows, picked = rows[ok], picked[ok]
    return Matches(rows.astype(np.int64), cols[picked].astype(np.int64), dist[rows, picked])


def score_frame(
    tel: FrameTelemetry, seen: WorldSnapshot, now: WorldSnapshot, scale: float = 1.0
) -> FrameDetection:
    """The detection of frame ``seen`` (rendered at ``scale`` image px per world px), whose
    report ``tel`` the loop acts on when the world is at ``now``."""
    robot_error = lag_error = None
    robot = tel.robot
    if tel.robot_state is RobotState.TRACKING and robot is not None and robot.x is not None:
        est = np.array([robot.x, robot.y], float)
        robot_error = float(np.linalg.norm(est - scale * seen.robot_pos))
        lag_error = float(np.linalg.norm(est - scale * now.robot_pos))
    found = robot_error is not None and robot_error <= scale * seen.robot_radius
    centres, radii = scale * seen.obstacle_pos, scale * seen.obstacle_radius
    if seen.rects.n:  # a rectangle is found where its blob's box centre is, within its reach
        centres = np.vstack([centres, scale * seen.rects.pos])
        radii = np.concatenate([radii, scale * seen.rects.circumradius])
    w, h = scale * seen.size[0], scale * seen.size[1]
    inside = inside_frame(centres, radii, (w, h))
    largest = WALL_FACTOR * float(radii.max(initial=0.0))
    det = np.array([o.center for o in tel.obstacles if o.radius <= largest], float).reshape(-1, 2)
    m = match(det, centres, radii, (w, h))
    errors = [round(float(e), 3) for e in m.distance]
    return FrameDetection(
        robot_found=found,
        robot_error=robot_error,
        lag_error=lag_error,
        cells=int(inside.sum()),
        recalled=int(inside[m.cols].sum()),
        detections=len(det),
        true_detections=len(m.rows),
        cell_errors=tuple(errors),
    )
