"""The stream's picture is the raw camera frame; the telemetry carries the overlay the
dashboard draws over it (plan path, the zone that triggered an escape, a click's outcome)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from backend.loop.contract import LoopParams
from backend.loop.frame_telemetry import PATH_TOLERANCE, escape_zone, simplify
from backend.loop.pipeline import FrameView, VisionPipeline
from backend.vision.config import PerceptionConfig, RobotConfig
from backend.vision.types import Obstacle, Perception, RobotEstimate, RobotState
from hardware.protocols import Frame
from hardware.sim.render import Renderer
from planners.escape.types import EscapeCase
from planners.navigation.types import Mode, NavDecision
from tests.backend.sim_fixtures import TINY

WIDTH = 256  # the stream width [px] (the frame is 500 px wide)


def _running(view: FrameView) -> tuple[VisionPipeline, Frame]:
    """A pipeline with the robot selected and a target set, and the next frame."""
    scene = TINY.build(1)
    renderer = Renderer.for_world(scene.world)
    pipe = VisionPipeline(
        LoopParams(robot_radius=10.0, frequency=scene.frequencies_hz[0]),
        PerceptionConfig(robot=RobotConfig(radius=10.0)),
        robot_speed_px=8.0,
        annotate_width=WIDTH,
        view=view,
    )
    snap = scene.world.snapshot()
    frame = Frame(renderer.render(snap), 0.0, 0)
    pipe.process(frame, active=False)
    pipe.select_robot(float(snap.robot_pos[0]), float(snap.robot_pos[1]))
    pipe.set_targets([(float(x), float(y)) for x, y in snap.targets])
    pipe.process(frame, active=True)
    return pipe, Frame(frame.image, 0.04, 1)


def test_the_streamed_picture_is_the_raw_frame_at_the_stream_size() -> None:
    pipe, frame = _running(FrameView.RAW)
    out = pipe.process(frame, active=True)
    assert out.telemetry.mode in (Mode.GLOBAL, Mode.ESCAPE) and out.telemetry.path
    h, w = frame.image.shape[:2]
    size = (WIDTH, round(h * WIDTH / w))
    expected = cv2.resize(frame.image, size, interpolation=cv2.INTER_LINEAR)
    np.testing.assert_array_equal(out.image(), expected)  # no HUD, no plan, no markers


def test_the_annotated_view_still_burns_in_the_hud_and_plan() -> None:
    raw_pipe, frame = _running(FrameView.RAW)
    pipe, _ = _running(FrameView.ANNOTATED)
    raw, annotated = raw_pipe.process(frame, True).image(), pipe.process(frame, True).image()
    assert annotated.shape == raw.shape
    corner = (slice(0, 40), slice(0, 120))  # the HUD box, top left
    assert np.abs(annotated[corner].astype(int) - raw[corner]).mean() > 10


def test_the_telemetry_carries_the_plan_path_from_the_robot_toward_the_target() -> None:
    pipe, frame = _running(FrameView.RAW)
    tel = pipe.process(frame, active=True).telemetry
    assert tel.mode is Mode.GLOBAL and len(tel.path) >= 2
    robot, target = tel.robot_xy, tel.target
    assert robot is not None and target is not None
    assert np.hypot(*np.subtract(tel.path[0], robot)) < 30
    assert np.hypot(*np.subtract(tel.path[-1], target)) < 1


def test_a_robot_click_reports_its_outcome_once_on_the_frame_that_tried_it() -> None:
    pipe, frame = _running(FrameView.RAW)
    assert pipe.process(frame, active=False).telemetry.selection is None  # none pending
    pipe.select_robot(3.0, 497.0)  # an empty corner: no blob within the click radius
    tel = pipe.process(frame, active=False).telemetry
    assert tel.selection is not None and tel.selection.click == (3.0, 497.0)
    assert tel.selection.error is not None and "no blob" in tel.selection.error
    assert pipe.process(frame, active=False).telemetry.selection is None
    robot = tel.robot_xy
    assert robot is not None  # the earlier robot is still tracked
    pipe.select_robot(*robot)
    ok = pipe.process(frame, active=False).telemetry.selection
    assert ok is not None and ok.error is None


def _scene(robot: tuple[float, float]) -> Perception:
    """Two round obstacles (safety radius 30 px) and a grid-cell contour, robot at ``robot``."""
    cells = np.array([[300.0, 100.0], [310.0, 100.0]])
    obstacles = (
        Obstacle(id=4, center=(100.0, 100.0), bbox=(80, 80, 40, 40), diameter=30, radius=30),
        Obstacle(id=7, center=(200.0, 100.0), bbox=(180, 80, 40, 40), diameter=30, radius=30),
        Obstacle(
            id=9, center=(305, 100), bbox=(295, 95, 20, 10), diameter=22, radius=40,
            cells=cells, cell_radius=12.0,
        ),
    )  # fmt: skip
    estimate = RobotEstimate(RobotState.TRACKING, robot, radius=5.0)
    return Perception(0, 0.0, (400, 400), estimate, obstacles, {})


def _escape(case: EscapeCase, aim: tuple[float, float] | None) -> NavDecision:
    steer = None if aim is None else np.array(aim)
    return NavDecision(Mode.ESCAPE, 0.0, steer, np.array([390.0, 100.0]), 0, None, case)


@pytest.mark.parametrize(
    ("robot", "case", "aim", "zone_id", "centre"),
    [
        # Case I: the arrow tip a = 2m − a' = (175, 100) is in obstacle 7's zone
        ((150.0, 100.0), EscapeCase.CASE_I, (125.0, 100.0), 7, (200.0, 100.0)),
        # Case II: m is in obstacle 4's zone; c' = 2m − c, so c = 2m − c' = (100, 100)
        ((120.0, 100.0), EscapeCase.CASE_II, (140.0, 100.0), 4, (100.0, 100.0)),
        # a grid cell of obstacle 9: tip (302, 100) lies in the cell at (300, 100)
        ((282.0, 100.0), EscapeCase.CASE_I, (262.0, 100.0), 9, (300.0, 100.0)),
        # the DQN has no temporary target: the zone with the least clearance to m
        ((215.0, 100.0), EscapeCase.RL, None, 7, (200.0, 100.0)),
    ],
)
def test_the_zone_that_triggered_the_escape_is_recovered_from_the_case(
    robot: tuple[float, float],
    case: EscapeCase,
    aim: tuple[float, float] | None,
    zone_id: int,
    centre: tuple[float, float],
) -> None:
    zone = escape_zone(_scene(robot), _escape(case, aim))
    assert zone is not None and zone.obstacle_id == zone_id and zone.center == centre
    assert zone.radius == (12.0 if zone_id == 9 else 30.0)


def test_no_zone_outside_escape_or_when_the_border_triggered_it() -> None:
    perc = _scene((150.0, 100.0))
    assert escape_zone(perc, _escape(EscapeCase.NONE, None)) is None
    assert escape_zone(perc, None) is None
    border = _scene((150.0, 5.0))  # the tip (150, −20) is beyond the top edge, in no zone
    assert escape_zone(border, _escape(EscapeCase.CASE_I, (150.0, 30.0))) is None


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    d = b - a
    t = 0.0 if not d.any() else float(np.clip(np.dot(p - a, d) / np.dot(d, d), 0.0, 1.0))
    return float(np.hypot(*(p - (a + t * d))))


@pytest.mark.parametrize("seed", range(5))
def test_the_drawn_path_keeps_its_ends_and_strays_at_most_the_tolerance(seed: int) -> None:
    rng = np.random.default_rng(seed)
    turns = np.cumsum(rng.normal(0.0, 0.3, 200))  # a wandering polyline, 5 px steps
    pts = np.cumsum(5.0 * np.stack([np.cos(turns), np.sin(turns)], axis=1), axis=0)
    kept = simplify(pts, PATH_TOLERANCE)
    assert kept[0] == 0 and kept[-1] == len(pts) - 1 and np.all(np.diff(kept) > 0)
    assert len(kept) < len(pts)
    for lo, hi in zip(kept, kept[1:], strict=False):
        for p in pts[lo + 1 : hi]:
            assert _segment_distance(p, pts[lo], pts[hi]) <= PATH_TOLERANCE + 1e-9
    straight = np.stack([np.linspace(0, 100, 50), np.full(50, 3.0)], axis=1)
    assert simplify(straight, PATH_TOLERANCE).tolist() == [0, 49]
