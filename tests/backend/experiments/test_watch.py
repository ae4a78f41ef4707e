"""The trial watch: contacts counted at their onset, the robot's path, the first plan per
target, and the robot selection's outcome."""

from __future__ import annotations

from typing import Any

import numpy as np

from backend.experiments.watch import TrialWatch, polyline_length
from backend.messages import RunState
from backend.telemetry import ObstacleTelemetry, SelectionTelemetry, TelemetryMessage
from backend.vision.types import RobotState
from tests.backend.fakes import telemetry_row


def idle(seq: int, **fields: Any) -> TelemetryMessage:
    row = telemetry_row(seq, float(seq), run_id=None, **fields)
    return row.model_copy(update={"state": RunState.IDLE})


#: A round cell of radius 10 px: its bounding box's half-diagonal is 10·√2 px.
OBSTACLE = ObstacleTelemetry(id=3, center=(100.0, 0.0), radius=10.0 * 2**0.5)


def frame(seq: int, x: float, **fields: Any) -> TelemetryMessage:
    return telemetry_row(seq, float(seq), robot={"x": x, "y": 0.0},
                         robot_state=RobotState.TRACKING, obstacles=(OBSTACLE,),
                         **fields)  # fmt: skip


def feed(watch: TrialWatch, *messages: TelemetryMessage) -> None:
    for m in messages:
        watch.on_frame(None, None, m)  # type: ignore[arg-type]  # neither is read


def test_contacts_count_at_their_onset_within_r_plus_the_robot_radius() -> None:
    watch = TrialWatch()
    watch.begin(robot_radius=5.0)
    # 84 px from the centre: clear (10 + 5 = 15); 86: touching; stays in; leaves; back in
    feed(watch, *(frame(i, x) for i, x in enumerate([0, 84, 86, 90, 80, 87, 88])))
    m = watch.measures()
    assert m.collisions == 2 and m.path_px == 84 + 2 + 4 + 10 + 7 + 1
    assert (m.start, m.running_s) == ((0.0, 0.0), 6.0)


def test_a_contact_counts_once_however_the_tracker_numbers_the_cells() -> None:
    watch = TrialWatch()
    watch.begin(robot_radius=5.0)
    renumbered = [OBSTACLE.model_copy(update={"id": 9}),
                  OBSTACLE.model_copy(update={"id": 4, "center": (100.0, 20.0)})]  # fmt: skip
    feed(watch, frame(0, 86.0), frame(1, 87.0).model_copy(update={"obstacles": tuple(renumbered)}))
    assert watch.measures().collisions == 1  # one contact episode, two track ids


def test_paused_frames_do_not_count_as_running_time() -> None:
    watch = TrialWatch()
    watch.begin(robot_radius=1.0)
    paused = frame(2, 0.0).model_copy(update={"state": RunState.PAUSED})
    feed(watch, frame(0, 0.0), frame(1, 0.0), paused, frame(5, 0.0), frame(6, 0.0))
    assert watch.measures().running_s == 2.0  # 0 → 1 and 5 → 6 [s, camera clock]


def test_only_the_first_running_run_is_measured() -> None:
    watch = TrialWatch()
    watch.begin(robot_radius=5.0)
    feed(watch, idle(0, robot={"x": 0.0, "y": 0.0}), frame(1, 10.0), frame(2, 20.0))
    other = telemetry_row(3, 3.0, run_id=2, robot={"x": 500.0, "y": 0.0})
    feed(watch, other)
    assert watch.measures().path_px == 10.0 and watch.measures().start == (10.0, 0.0)


def test_the_plan_length_is_the_first_plan_of_each_target() -> None:
    watch = TrialWatch()
    watch.begin(robot_radius=1.0)
    leg0, later, leg1 = [(0.0, 0.0), (3.0, 4.0)], [(0.0, 0.0), (30.0, 40.0)], [(0.0, 0.0), (0, 7.0)]
    feed(watch, frame(0, 0.0, target_index=0, path=tuple(leg0)),
         frame(1, 1.0, target_index=0, path=tuple(later)),
         frame(2, 2.0, target_index=1, path=tuple(leg1)))  # fmt: skip
    assert watch.measures().plan_px == 5.0 + 7.0


def test_the_selection_outcome_is_the_frame_that_reports_it() -> None:
    watch = TrialWatch()
    watch.clicked()
    assert watch.selected() == (False, None)
    failed = SelectionTelemetry(click=(1.0, 1.0), error="no blob within 40 px")
    feed(watch, idle(0, selection=failed))
    assert watch.selected() == (True, "no blob within 40 px")
    watch.clicked()  # a pipeline that selects at once: two frames tracking
    feed(watch, frame(1, 0.0))
    assert watch.selected() == (False, None)
    feed(watch, frame(2, 0.0))
    assert watch.selected() == (True, None) and watch.tracking
    feed(watch, idle(3))  # unselected: a "previous" robot must be clicked again
    assert not watch.tracking


def test_polyline_length() -> None:
    pts = [(float(x), float(x) ** 2) for x in np.linspace(0, 1, 5)]
    assert polyline_length(pts) == sum(
        float(np.hypot(b[0] - a[0], b[1] - a[1])) for a, b in zip(pts, pts[1:], strict=False)
    )
    assert polyline_length([]) == 0.0
