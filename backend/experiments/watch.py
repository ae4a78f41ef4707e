"""What a protocol measures on each frame of its runs, on the runner's thread and in
microseconds: contacts between the robot and obstacles, the length the robot travelled and
the length of the navigator's plans.

The robot *touches* an obstacle on a frame where its centre is within ``R + r`` of the
obstacle's centre: R the robot radius of the loop parameters, r = ½·d/√2 the radius of the
round cell whose bounding box has the telemetry's diagonal d (its ``radius`` is ½·d, Eq. 2),
both [px].  A *collision* is a frame that touches one after a frame
that touched none: the paper's collision (the robot hitting a cell or particle, Fig. 7), not
an entry into a safety zone.  Counting contact episodes, not obstacles, keeps a tracker that
renumbers a cell while the robot leans on it (or a cluster of cells) from counting it again.
The plan length of a leg is the length of the first plan the navigator made for that target
(AGP, Algorithm 3).
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from dataclasses import dataclass, replace

from backend.loop.contract import AnnotatedImage
from backend.loop.status import RunnerObserver, RunnerStatus
from backend.messages import Event, RunState
from backend.telemetry import SelectionTelemetry, TelemetryMessage
from backend.vision.types import RobotState
from hardware.protocols import Frame

Point = tuple[float, float]


@dataclass(frozen=True, slots=True)
class RunMeasures:
    """One run's measures so far: contacts, the robot's path [px], the first plan of each
    leg summed [px] (None: the navigator made none), the robot's first position [px], and how
    long it has run [s] by the camera's clock (simulated time on an accelerated sim; paused
    frames not counted)."""

    collisions: int = 0
    path_px: float = 0.0
    plan_px: float | None = None
    start: Point | None = None
    running_s: float = 0.0


class TrialWatch:
    """Measures the frames of one run at a time (:meth:`begin`); the runner's thread writes,
    the protocol's thread reads :meth:`measures` (a snapshot under a lock)."""

    def __init__(self) -> None:
        #: Told of every frame first (a characterisation's field rig), on the runner's thread.
        self.frame_listener: Callable[[Frame, TelemetryMessage], None] | None = None
        self._lock = threading.Lock()
        self._run_id: int | None = None
        self._robot_radius = 0.0
        self._selection: SelectionTelemetry | None = None
        self._tracked_after = 0
        self._tracking = False
        self._reset()

    def _reset(self) -> None:
        self._touching = False
        self._last: Point | None = None
        self._legs: dict[int, float] = {}
        self._t: float | None = None  # the last running frame's capture time [s]
        self._m = RunMeasures()

    def begin(self, robot_radius: float) -> None:
        """Measure the next run that starts, with the robot radius R [px]."""
        with self._lock:
            self._run_id, self._robot_radius = None, robot_radius
            self._reset()

    def measures(self) -> RunMeasures:
        with self._lock:
            return self._m

    def clicked(self) -> None:
        """A robot selection was asked for: :meth:`selected` waits for its outcome."""
        with self._lock:
            self._selection = None
            self._tracked_after = 0

    def selected(self) -> tuple[bool, str | None]:
        """Whether the selection's outcome is known, and its error (None: the robot is
        tracked).  Known on the frame that reports it, or, for a pipeline that selects at
        once (and reports no selection), after two frames tracking the robot."""
        with self._lock:
            sel = self._selection
            if sel is not None:
                return True, sel.error
            return self._tracked_after >= 2, None

    @property
    def tracking(self) -> bool:
        """Whether the last frame tracked the robot."""
        return self._tracking

    def on_frame(self, image: AnnotatedImage, frame: Frame, message: TelemetryMessage) -> None:
        listener = self.frame_listener
        if listener is not None:
            listener(frame, message)
        self._tracking = message.robot_state == RobotState.TRACKING
        with self._lock:
            if message.selection is not None:
                self._selection = message.selection
            self._tracked_after += message.robot_state == RobotState.TRACKING
        if message.run_id is None:
            return
        with self._lock:
            if self._run_id is None and message.state == RunState.RUNNING:
                self._run_id = message.run_id
            if message.run_id != self._run_id:
                return
            if message.state == RunState.RUNNING:
                self._measure(message)
            else:
                self._t = None  # paused: the time until it runs again is not counted

    def _measure(self, message: TelemetryMessage) -> None:
        robot, m = message.robot_xy, self._m
        running = m.running_s + (0.0 if self._t is None else message.t_capture - self._t)
        self._t = message.t_capture
        if robot is None:
            self._m = replace(m, running_s=running)
            return
        start = m.start or robot
        path = m.path_px + (0.0 if self._last is None else math.dist(self._last, robot))
        self._last = robot
        touching = any(
            math.dist(o.center, robot) < o.radius / math.sqrt(2.0) + self._robot_radius
            for o in message.obstacles
        )
        collisions = m.collisions + (touching and not self._touching)
        self._touching = touching
        leg = message.target_index
        if leg is not None and leg not in self._legs and len(message.path) > 1:
            self._legs[leg] = polyline_length(message.path)
        plan = sum(self._legs.values()) if self._legs else None
        self._m = RunMeasures(collisions, path, plan, start, running)

    def on_event(self, event: Event) -> None:
        return None

    def on_state(self, status: RunnerStatus) -> None:
        return None

    def on_run(self, run_id: int | None) -> None:
        return None


def polyline_length(points: tuple[Point, ...] | list[Point]) -> float:
    """The length of a polyline [px]."""
    return sum(math.dist(a, b) for a, b in zip(points, points[1:], strict=False))


class Fanout:
    """A :class:`~backend.loop.status.RunnerObserver` that tells several, in order (the
    service's hub first, then the protocol's watch)."""

    def __init__(self, *observers: RunnerObserver) -> None:
        self.observers = observers

    def on_frame(self, image: AnnotatedImage, frame: Frame, message: TelemetryMessage) -> None:
        for o in self.observers:
            o.on_frame(image, frame, message)

    def on_event(self, event: Event) -> None:
        for o in self.observers:
            o.on_event(event)

    def on_state(self, status: RunnerStatus) -> None:
        for o in self.observers:
            o.on_state(status)

    def on_run(self, run_id: int | None) -> None:
        for o in self.observers:
            o.on_run(run_id)
