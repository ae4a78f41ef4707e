"""Detection figures against the simulator's truth: a perfect report scores 100 %, a missed or a
spurious cell, a merged pair, an off-target robot and latency each cost what they should."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from backend.scenarios.detection import DetectionTally, FrameDetection, score_frame
from backend.telemetry import FrameTelemetry, ObstacleTelemetry, RobotTelemetry
from backend.vision.types import RobotState
from hardware.sim.disks import Disks
from hardware.sim.scenes import open_field
from hardware.sim.world import WorldSnapshot

CELLS = np.array([[100.0, 100.0], [300.0, 100.0], [200.0, 250.0], [495.0, 200.0]])
RADII = np.array([20.0, 20.0, 30.0, 20.0])  # the last one is cut by the right border (x < 500)


def _truth() -> WorldSnapshot:
    world = open_field(0, size=(500, 400), n_dynamic=0, n_static=0).world
    world.obstacles = Disks(CELLS, np.zeros((4, 2)), RADII, np.ones(4, bool))
    world.robot.pos[:] = (50.0, 350.0)
    return world.snapshot()


def _report(centres: list[tuple[float, float]], robot: tuple[float, float] | None,
            radius: float = 20.0) -> FrameTelemetry:  # fmt: skip
    return FrameTelemetry(
        robot_state=RobotState.TRACKING if robot else RobotState.LOST,
        robot=RobotTelemetry(x=robot[0], y=robot[1]) if robot else None,
        obstacles=tuple(
            ObstacleTelemetry(id=i, center=c, radius=radius) for i, c in enumerate(centres)
        ),  # fmt: skip
    )


def test_a_perfect_report_scores_full_recall_and_precision() -> None:
    truth = _truth()
    report = _report([tuple(c) for c in CELLS], (50.0, 350.0))
    d = score_frame(report, truth, truth)
    assert d == FrameDetection(True, 0.0, 0.0, cells=3, recalled=3, detections=4,
                               true_detections=4, cell_errors=(0.0,) * 4)  # fmt: skip


def test_missed_spurious_and_merged_cells_cost_recall_and_precision() -> None:
    truth = _truth()
    # cell 0 found 8 px off (within ½·r), cell 1 missed, cell 2 found 16 px off (beyond ½·r),
    # a spurious blob far from every cell, the border cell's visible part found 15 px inside
    report = _report([(108.0, 100.0), (216.0, 250.0), (400.0, 380.0), (480.0, 200.0)], None)
    d = score_frame(report, truth, truth)
    assert (d.cells, d.recalled, d.detections, d.true_detections) == (3, 1, 4, 2)
    assert sorted(d.cell_errors) == [8.0, 15.0]
    assert not d.robot_found and d.robot_error is None


def test_walls_are_not_cells() -> None:
    truth = _truth()
    report = _report([tuple(c) for c in CELLS], None)
    wall = ObstacleTelemetry(id=9, center=(250.0, 5.0), radius=250.0)  # a wall band's ½·d
    with_wall = report.model_copy(update={"obstacles": (*report.obstacles, wall)})
    assert score_frame(with_wall, truth, truth).detections == 4
    blob = report.model_copy(update={"obstacles": (*report.obstacles, wall.model_copy(
        update={"radius": 60.0}))})  # fmt: skip
    assert score_frame(blob, truth, truth).detections == 5  # a merged pair's size counts


def test_the_robot_is_found_within_its_radius_and_latency_shows_as_lag() -> None:
    truth = _truth()
    r = truth.robot_radius
    near = score_frame(_report([], (50.0 + 0.9 * r, 350.0)), truth, truth)
    far = score_frame(_report([], (50.0 + 1.1 * r, 350.0)), truth, truth)
    assert near.robot_found and not far.robot_found
    assert near.robot_error == pytest.approx(0.9 * r)
    later = dataclasses.replace(truth, robot_pos=truth.robot_pos + [30.0, 40.0])
    lagged = score_frame(_report([], (50.0, 350.0)), truth, later)
    assert lagged.robot_error == 0.0 and lagged.lag_error == pytest.approx(50.0)


def test_a_scaled_frame_is_scored_in_image_pixels() -> None:
    truth = _truth()
    report = _report([tuple(0.5 * c) for c in CELLS], (25.0, 175.0))
    d = score_frame(report, truth, truth, scale=0.5)
    assert d.robot_found and d.robot_error == 0.0 and d.recalled == 3


def test_tallies_pool_into_rates_and_percentiles() -> None:
    a, b = DetectionTally(), DetectionTally()
    a.add(FrameDetection(True, 1.0, 2.0, cells=4, recalled=3, detections=4, true_detections=3))
    b.add(FrameDetection(False, None, None, cells=4, recalled=1, detections=2, true_detections=2))
    b.add(FrameDetection(True, 3.0, 4.0, cells=2, recalled=2, detections=2, true_detections=1))
    s = DetectionTally.pooled([a, b]).summary()
    assert s.frames == 3 and s.robot_found_rate == pytest.approx(2 / 3)
    assert s.obstacle_recall == pytest.approx(6 / 10)
    assert s.obstacle_precision == pytest.approx(6 / 8)
    assert s.robot_error_p50 == 2.0 and s.lag_error_p50 == 3.0
    assert DetectionTally().summary().robot_error_p50 is None
