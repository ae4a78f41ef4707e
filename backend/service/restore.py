"""Put a saved operator state (:mod:`backend.service.operator_state`) back into the runner.

The loop parameters go into the :class:`~backend.loop.status.RunnerConfig` before the runner
starts (:func:`restored_config`).  The rest is applied by :class:`Restorer` on a thread of its
own, through the runner's ordinary actions (applied between cycles, as a request's are):

- targets and waypoints at once; a point outside the frame is dropped, as ``POST`` refuses it;
- once the first frame is processed, the robot selection at its last known position (as
  ``POST /api/robot``: when the tracker finds no robot there, its selection failure is the
  event that says so);
- each inflation δ on the obstacle seen now whose disc holds the saved centre (a new tracker
  gives new ids; the saved id is used only when no centre was saved or the pipeline lists
  no obstacles).

One event then says what was restored and what was not.  Only after it does the
:class:`~backend.service.operator_state.StateSaver` start, so a service stopped mid-restore
never overwrites the saved file with a half-restored state.
"""

from __future__ import annotations

import logging
import math
import threading
from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import replace
from typing import Any

from pydantic import JsonValue

from backend.loop.contract import OperatorError
from backend.loop.runner import Runner
from backend.loop.status import ActionRejected, RunnerConfig
from backend.messages import EventKind, Severity
from backend.service.operator_state import OperatorState, SavedInflation
from backend.service.schemas import PointIn
from backend.telemetry import ObstacleTelemetry, Point

log = logging.getLogger(__name__)
#: How long a restore waits for the runner to answer one action [s].
ACTION_WAIT_S = 10.0
#: The latest frame's obstacles (None before the first frame).
Obstacles = Callable[[], tuple[ObstacleTelemetry, ...] | None]


class NotRestored(Exception):
    """One item of the saved state that could not be put back, with the reason."""


def restored_config(
    config: RunnerConfig, state: OperatorState | None, rig_name: str | None = None
) -> RunnerConfig:
    """``config`` with the saved loop parameters and lost-frame limit, the scale while the
    rig's own is unchanged, and the accepted speed model when it was fitted on ``rig_name``."""
    if state is None:
        return config
    lost = state.params.lost_robot_frames or config.lost_robot_frames
    scale = state.scale
    same_rig = scale is not None and scale.rig_um_per_px == config.um_per_px
    um = scale.um_per_px if scale is not None and same_rig else config.um_per_px
    objective = scale.objective if scale is not None and same_rig else None
    fitted = state.speed_model
    model = fitted.model() if fitted is not None and fitted.rig == rig_name else None
    return replace(
        config, params=state.loop_params(config.params), lost_robot_frames=lost, um_per_px=um,
        objective=objective, speed_model=model,
    )  # fmt: skip


def plural(n: int, word: str) -> str:
    return f"{n} {word}{'' if n == 1 else 's'}"


def match_obstacle(entry: SavedInflation, seen: tuple[ObstacleTelemetry, ...]) -> int:
    """The id, now, of the obstacle an inflation was saved for: the nearest one whose disc
    (centre, radius [px]) holds the saved centre; the saved id when none was saved or the
    pipeline lists no obstacles."""
    if entry.at is None or not seen:
        return entry.obstacle
    x, y = entry.at.x, entry.at.y
    near = [(math.hypot(o.center[0] - x, o.center[1] - y), o) for o in seen]
    inside = [(d, o) for d, o in near if d <= max(o.radius, 1.0)]
    if not inside:
        raise NotRestored(f"δ {entry.delta:g} px: no obstacle at ({x:.0f}, {y:.0f}) now")
    return min(inside, key=lambda pair: pair[0])[1].id


class Restorer:
    """Applies ``state`` to ``runner`` (see the module docstring), then calls ``done()``."""

    def __init__(
        self,
        runner: Runner,
        state: OperatorState,
        frame_size: tuple[int, int],
        obstacles: Obstacles,
        done: Callable[[], None],
        frame_wait_s: float = 30.0,
    ) -> None:
        self.runner, self.state, self.frame_size = runner, state, frame_size
        self.obstacles, self.done, self.frame_wait_s = obstacles, done, frame_wait_s
        self.refused: list[str] = []  # what was not restored, and why
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._work, name="operator-restore", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def close(self) -> None:
        """Give up a restore still in progress (the saver then never starts)."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=ACTION_WAIT_S + 5)

    def _work(self) -> None:
        try:
            self._restore()
        except Exception:
            log.exception("restoring the operator state failed")
        if not self._stop.is_set():
            self.done()

    def _restore(self) -> None:
        st, runner = self.state, self.runner
        targets = self._in_frame("target", st.targets)
        waypoints = self._in_frame("waypoint", st.waypoints)
        self._try("targets", lambda: runner.edit_points("targets", lambda _: targets))
        self._try("waypoints", lambda: runner.edit_points("waypoints", lambda _: waypoints))
        robot, inflated = None, 0
        if (st.robot is not None or st.inflation) and self._first_frame():
            if (saved := st.robot) is not None:
                found = self._try("robot", lambda: runner.select_robot(saved.x, saved.y))
                robot = (saved.x, saved.y) if found else None
            seen = self.obstacles() or ()
            inflated = sum(self._inflate(entry, seen) for entry in st.inflation)
        if not self._stop.is_set():
            self._report(len(targets), len(waypoints), inflated, robot)

    def _in_frame(self, what: str, points: list[PointIn]) -> list[Point]:
        width, height = self.frame_size
        kept: list[Point] = []
        for i, p in enumerate(points):
            if 0 <= p.x < width and 0 <= p.y < height:
                kept.append((p.x, p.y))
            else:
                self.refused.append(
                    f"{what} {i} ({p.x:g}, {p.y:g}): outside the {width}×{height} px frame"
                )
        return kept

    def _first_frame(self) -> bool:
        """Wait until the runner has processed a frame (the pipeline needs one to select)."""
        waited = 0.0
        while self.runner.status.seq < 0 or self.obstacles() is None:
            if self._stop.wait(0.05):
                return False
            waited += 0.05
            if waited >= self.frame_wait_s:
                self.refused.append(f"robot and inflation: no frame within {self.frame_wait_s:g} s")
                return False
        return True

    def _inflate(self, entry: SavedInflation, seen: tuple[ObstacleTelemetry, ...]) -> int:
        what = f"inflation of obstacle {entry.obstacle}"
        try:
            obstacle = match_obstacle(entry, seen)
        except NotRestored as exc:
            self.refused.append(f"{what}, {exc}")
            return 0
        return int(self._try(what, lambda: self.runner.set_inflation(obstacle, entry.delta)))

    def _try(self, what: str, action: Callable[[], Future[Any]]) -> bool:
        """Run one runner action and wait for it; a refusal is noted with the loop's reason."""
        try:
            action().result(ACTION_WAIT_S)
        except (OperatorError, ActionRejected, TimeoutError) as exc:
            self.refused.append(f"{what}: {exc or type(exc).__name__}")
            return False
        except Exception as exc:  # a defect: logged with its traceback, the rest goes on
            log.exception("restoring %s failed", what)
            self.refused.append(f"{what}: {type(exc).__name__}: {exc}")
            return False
        return True

    def _report(self, targets: int, waypoints: int, inflated: int, robot: Point | None) -> None:
        parts = [
            plural(targets, "target"),
            plural(waypoints, "waypoint"),
            plural(inflated, "inflation"),
            "no robot" if robot is None else f"robot at ({robot[0]:.0f}, {robot[1]:.0f})",
            "the loop parameters",
        ]
        message = "restored " + ", ".join(parts)
        if self.refused:
            message += "; not restored: " + "; ".join(self.refused)
        data: dict[str, JsonValue] = {
            "targets": targets,
            "waypoints": waypoints,
            "inflations": inflated,
            "robot": None if robot is None else list(robot),
            "refused": list(self.refused),
            "saved_at": self.state.saved_at,
        }
        severity = Severity.WARNING if self.refused else Severity.INFO
        self.runner.event(EventKind.OPERATOR_STATE_RESTORED, severity, message, None, **data)
        if self.refused:
            log.warning("operator state partly restored: %s", message)
