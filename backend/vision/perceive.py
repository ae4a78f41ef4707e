"""The per-frame perception pipeline: ``Perceiver.process(frame) -> Perception``.

Stages (timed, [ms]): gray (flat-fielded when the segmentation asks) → mask → robot (window
search, α–β) → contours (robot erased) → cells (grid discretisation) → track (Hungarian ids,
velocities).  Safety radii follow paper Eq. 2 with the per-obstacle inflation δ_i of the
supplementary path modification: r_i = ½·√(w²+h²) + R + δ_i.  ``inflation`` maps track id
→ δ_i [px] and is set by the caller.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TypeVar

import numpy as np
from numpy.typing import NDArray

from backend.vision.cells import discretise, select_for_cells
from backend.vision.config import PerceptionConfig
from backend.vision.obstacle_tracker import Assignment, ObstacleTracker
from backend.vision.robot_tracker import RobotTracker, pick_blob
from backend.vision.segment import Blobs, check_image, find_blobs, flat_gray, foreground_mask
from backend.vision.tuning import MaskFrame, MaskTap
from backend.vision.types import Obstacle, Perception, RobotState, VisionError
from hardware.protocols import Frame

T = TypeVar("T")
_NO_CELLS = np.zeros((0, 2))
_NO_GROUPS = np.zeros(0, np.int32)
_NO_CELLS.flags.writeable = False
_NO_GROUPS.flags.writeable = False


#: Largest frame gap [frames] the trackers extrapolate over in one step (1 s at 25 fps).
MAX_GAP = 25


class Perceiver:
    """Stateful perception for one camera stream.

    One worker thread calls :meth:`process`; :meth:`select_robot` and ``inflation`` may be
    set from another thread (single attribute writes, picked up on the next frame); ``config``
    is replaced between frames, on the worker thread.  ``tap`` hands the frame's mask to a
    viewer who asked for it; ``level`` is the last frame's global threshold [gray level] (None
    for adaptive and HSV, or before any frame).
    """

    def __init__(self, config: PerceptionConfig | None = None) -> None:
        self.config = config or PerceptionConfig()
        self.robot = RobotTracker(self.config.robot)
        self.tracker = ObstacleTracker(self.config.track)
        self.inflation: dict[int, float] = {}
        self._frame = -1  # camera frame index: advances by the seq gap (dropped frames count)
        self._seq: int | None = None
        self._click: tuple[float, float] | None = None
        self.tap = MaskTap()
        self.level: int | None = None

    def select_robot(self, click: tuple[float, float]) -> None:
        """Select the microrobot at ``click`` [px] on the next processed frame."""
        self._click = (float(click[0]), float(click[1]))

    def clear_robot(self) -> None:
        self._click = None
        self.robot.clear()

    def reset(self) -> None:
        """Forget every track (new video, new field of view)."""
        self.clear_robot()
        self.tracker = ObstacleTracker(self.config.track)
        self._frame = -1
        self._seq = None

    def _gap(self, seq: int) -> int:
        """Camera frames since the last processed one (1 on the first frame, or when the
        sequence restarts); at most ``MAX_GAP``, so one long stall cannot fling a track."""
        last, self._seq = self._seq, seq
        return 1 if last is None or seq <= last else min(seq - last, MAX_GAP)

    def process(self, frame: Frame) -> Perception:
        """Perceive one frame.  Raises :class:`VisionError` for a bad image or failed click
        (the click is then discarded and the previous robot state kept)."""
        t0 = time.perf_counter()
        image = check_image(frame.image)
        shape = (int(image.shape[0]), int(image.shape[1]))
        seg = self.config.segment
        timings: dict[str, float] = {}
        gray = _timed(timings, "gray", lambda: flat_gray(image, seg))
        sg = _timed(timings, "mask", lambda: foreground_mask(image, gray, seg))
        mask, scale = sg.mask, sg.scale
        self.level = sg.level
        shown = mask.copy() if self.tap.wanted() else None  # before the robot is erased
        self._frame += self._gap(frame.seq)
        click, self._click = self._click, None
        t = time.perf_counter()
        if click is None:
            self.robot.update(self._frame, gray, mask, scale)
            self.robot.erase(mask, scale)
        timings["robot"] = _ms(t)
        blobs = _timed(timings, "contours", lambda: find_blobs(sg, seg, shape))
        if click is not None:
            t = time.perf_counter()
            blobs = self._select(blobs, click, gray, mask, shape)
            timings["robot"] += _ms(t)
        t = time.perf_counter()
        assignment = self.tracker.update(self._frame, blobs, shape)
        timings["track"] = _ms(t)
        obstacles = _timed(timings, "cells", lambda: self._obstacles(blobs, assignment))
        timings["total"] = _ms(t0)
        if shown is not None:
            self.tap.publish(MaskFrame(frame.seq, shown, scale, shape, sg.level, len(obstacles)))
        return Perception(
            seq=frame.seq,
            t_capture=frame.t_capture,
            shape=shape,
            robot=self.robot.estimate(),
            obstacles=obstacles,
            timings=timings,
            um_per_px=self.config.um_per_px,
        )

    def _select(
        self,
        blobs: Blobs,
        click: tuple[float, float],
        gray: NDArray[np.uint8],
        mask: NDArray[np.uint8],
        shape: tuple[int, int],
    ) -> Blobs:
        """Pick the robot blob at ``click``, start tracking it, and drop it from the blobs.

        When no blob of the robot's size is at the click (the mask merged the bead with a
        vessel wall or a cell), a Janus bead of known radius R is selected from its cap in
        the gray image (:meth:`RobotTracker.select_bead`) and the blobs are kept."""
        try:
            i = pick_blob(blobs, click, shape, self.config.robot.click_radius)
        except VisionError:
            if self.robot.select_bead(self._frame, gray, click):
                return blobs
            raise
        if self._too_big(blobs, i) and self.robot.select_bead(self._frame, gray, click):
            return blobs
        c = blobs.centers[i]
        extent = float(blobs.bbox[i, 2:4].max())
        self.robot.select(self._frame, gray, mask, blobs.scale, (float(c[0]), float(c[1])), extent)
        if self.robot.state is not RobotState.TRACKING:
            raise VisionError("robot selection failed")
        return blobs.without(i)

    def _too_big(self, blobs: Blobs, i: int) -> bool:
        """Blob ``i`` is far larger than a robot of the configured radius R (merged)."""
        r = self.config.robot.radius
        return r is not None and float(blobs.bbox[i, 2:4].max()) > 4.0 * r

    def _obstacles(self, blobs: Blobs, assignment: Assignment) -> tuple[Obstacle, ...]:
        """Build the typed obstacles; per-blob values are converted to Python lists once."""
        R = self.robot.radius
        split = select_for_cells(blobs, self.config.cells).tolist()
        ids = assignment.ids.tolist()
        rows = zip(
            ids,
            blobs.centers.tolist(),
            blobs.bbox.tolist(),
            blobs.diameters.tolist(),
            assignment.velocities.tolist(),
            blobs.areas.tolist(),
            blobs.border.tolist(),
            strict=True,
        )
        out: list[Obstacle] = []
        for i, (tid, c, box, d, v, area, border) in enumerate(rows):
            delta = float(self.inflation.get(tid, 0.0))
            centers, groups, r_cell = _NO_CELLS, _NO_GROUPS, 0.0
            if split[i]:
                cells = discretise(blobs.contours[i], blobs.scale, self.config.cells)
                centers, groups, r_cell = cells.centers, cells.groups, cells.radius(R, delta)
            out.append(
                Obstacle(
                    id=tid,
                    center=(c[0], c[1]),
                    bbox=(box[0], box[1], box[2], box[3]),
                    diameter=d,
                    radius=0.5 * d + R + delta,
                    velocity=(v[0], v[1]),
                    area=area,
                    inflation=delta,
                    touches_border=border,
                    cells=centers,
                    cell_groups=groups,
                    cell_radius=r_cell,
                )
            )
        return tuple(out)


def _ms(t0: float) -> float:
    return (time.perf_counter() - t0) * 1e3


def _timed(timings: dict[str, float], name: str, fn: Callable[[], T]) -> T:
    t0 = time.perf_counter()
    result = fn()
    timings[name] = _ms(t0)
    return result
