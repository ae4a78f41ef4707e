"""The perception probe of pipeline mode: errors against the truth, latency after a bounce,
and every collision traced to the error that hid it (hand-built frames with a known answer),
plus one short rendered run of the tiny scene."""

from __future__ import annotations

import math

import numpy as np
import pytest

from backend.loop.contract import Controller
from backend.loop.pipeline import observation
from backend.scenarios.episode import run_scenario
from backend.scenarios.perception_error import (
    Cause,
    CollisionCause,
    PerceptionErrorTally,
    PerceptionProbe,
)
from backend.scenarios.types import PerceptionFixes, RunConfig
from backend.vision.types import Obstacle, Perception, RobotEstimate, RobotState
from hardware.protocols import FieldCommand
from hardware.sim.world import WorldSnapshot
from tests.backend.sim_fixtures import TINY

R = 10.0  # robot radius [px]
SPEED = 5.0  # commanded robot speed [px/frame]
SIZE = (400, 400)


def _snap(
    frame: int,
    robot: tuple[float, float],
    centres: list[tuple[float, float]],
    velocities: list[tuple[float, float]],
    radii: list[float],
    collisions: int = 0,
) -> WorldSnapshot:
    n = len(centres)
    return WorldSnapshot(
        frame=frame,
        t=frame / 25.0,
        size=SIZE,
        robot_pos=np.array(robot, float),
        robot_vel=np.zeros(2),
        robot_radius=R,
        command=FieldCommand.off(),
        obstacle_pos=np.array(centres, float).reshape(n, 2),
        obstacle_vel=np.array(velocities, float).reshape(n, 2),
        obstacle_radius=np.array(radii, float),
        obstacle_static=np.zeros(n, bool),
        targets=np.array([[350.0, 350.0]]),
        target_vel=np.zeros((1, 2)),
        wall=None,
        collisions=collisions,
        wall_collisions=0,
        contact_frames=0,
        in_contact=False,
    )


def _blob(tid: int, centre: tuple[float, float], r: float, v: tuple[float, float]) -> Obstacle:
    """A round detection of physical radius r: box diagonal d = 2√2·r, safety ½·d + R."""
    d = 2.0 * math.sqrt(2.0) * r
    box = (int(centre[0] - r), int(centre[1] - r), int(2 * r), int(2 * r))
    return Obstacle(id=tid, center=centre, bbox=box, diameter=d, radius=0.5 * d + R, velocity=v)


def _perc(robot: tuple[float, float], obstacles: tuple[Obstacle, ...]) -> Perception:
    est = RobotEstimate(RobotState.TRACKING, position=robot, radius=R)
    return Perception(0, 0.0, (SIZE[1], SIZE[0]), est, obstacles, {})


def _collide(
    est: tuple[Obstacle, ...], truth: WorldSnapshot, heading: float | None
) -> CollisionCause:
    """One decision on ``est`` while the world is ``truth``; then a contact with disk 0."""
    probe = PerceptionProbe(seed=7)
    probe.world(truth)
    perc = _perc((float(truth.robot_pos[0]), float(truth.robot_pos[1])), est)
    obs = observation(perc, SPEED)
    probe.frame(perc, obs, heading, "global", False, truth, truth)
    touching = (float(truth.robot_pos[0]) + R + truth.obstacle_radius[0], 100.0)
    after = _snap(1, (100.0, 100.0), [touching], [(0.0, 0.0)], [float(truth.obstacle_radius[0])], 1)
    tally = probe.finish(after)
    assert len(tally.collisions) == 1
    c = tally.collisions[0]
    assert c.seed == 7 and c.obstacle == 0 and c.frame == 1
    return c


def test_a_moving_disk_reported_at_rest_is_a_velocity_cause() -> None:
    # the disk closes at 5 px/frame: the truth's forecast of rolling east meets it at t = 3;
    # reported at rest, the veto checks it one frame ahead only and sees 25 px of room
    truth = _snap(0, (100.0, 100.0), [(150.0, 100.0)], [(-5.0, 0.0)], [10.0])
    blob = _blob(1, (150.0, 100.0), 10.0, (0.0, 0.0))
    assert _collide((blob,), truth, 0.0).cause is Cause.VELOCITY


@pytest.mark.parametrize("buffer", [False, True])
def test_zone_radii_are_scored_against_the_oracles(buffer: bool) -> None:
    truth = _snap(0, (100.0, 100.0), [(150.0, 100.0)], [(-5.0, 0.0)], [10.0])
    probe = PerceptionProbe(seed=0)
    probe.world(truth)
    perc = _perc((100.0, 100.0), (_blob(1, (150.0, 100.0), 10.0, (-4.0, 0.0)),))
    probe.frame(perc, observation(perc, SPEED, buffer), 0.0, "global", False, truth, truth)
    s = probe.tally.summary()
    assert s.reported_static_rate == 0.0 and s.velocity_error.p50 == pytest.approx(1.0)
    assert s.contact_error.p50 == pytest.approx(0.0, abs=1e-9)  # d/(2√2) + R = r + R
    delta = SPEED + 5.0  # the oracle's δ = v_m + v_c,max
    # without the buffer the safety radius is ½·d + R = √2·r + R, against r + R + δ; with it,
    # r + R + v_m + v̂_c,max, short of the oracle's by the speed error (1 px/frame)
    expected = -1.0 if buffer else (math.sqrt(2.0) - 1.0) * 10 - delta
    assert s.safety_error.p50 == pytest.approx(expected, abs=1e-3)
    assert s.filter_contact_error_small.p50 == pytest.approx(s.safety_error.p50)


def test_an_undetected_disk_is_missed() -> None:
    truth = _snap(0, (100.0, 100.0), [(150.0, 100.0)], [(-5.0, 0.0)], [10.0])
    c = _collide((), truth, 0.0)
    assert c.cause is Cause.MISSED and not c.detected and not c.in_blob
    merged = _blob(1, (170.0, 100.0), 25.0, (-5.0, 0.0))  # it and a neighbour seen as one blob
    c = _collide((merged,), truth, 0.0)
    assert c.cause is Cause.MISSED and c.in_blob


def test_a_collision_the_estimate_forecast_too_is_foreseen() -> None:
    truth = _snap(0, (100.0, 100.0), [(150.0, 100.0)], [(-5.0, 0.0)], [10.0])
    blob = _blob(1, (150.0, 100.0), 10.0, (-5.0, 0.0))
    assert _collide((blob,), truth, 0.0).cause is Cause.FORESEEN


def test_a_collision_the_truth_did_not_forecast_is_unforeseen() -> None:
    # the disk moves away and the robot holds: nothing in the forecast touches
    truth = _snap(0, (100.0, 100.0), [(150.0, 100.0)], [(5.0, 0.0)], [10.0])
    blob = _blob(1, (150.0, 100.0), 10.0, (5.0, 0.0))
    assert _collide((blob,), truth, None).cause is Cause.UNFORESEEN


def test_a_radius_seen_too_small_is_a_position_cause() -> None:
    # a static disk 1 px inside the veto's margin one step ahead; seen 5 px smaller it is clear
    truth = _snap(0, (100.0, 100.0), [(126.0, 100.0)], [(0.0, 0.0)], [10.0])
    blob = _blob(1, (126.0, 100.0), 5.0, (0.0, 0.0))
    assert _collide((blob,), truth, 0.0).cause is Cause.POSITION


def test_a_velocity_estimate_three_frames_behind_shows_a_lag_of_three() -> None:
    probe = PerceptionProbe(seed=0)
    x, v_true = 200.0, []
    for t in range(40):
        v_true.append(2.0 if t < 10 else -2.0)
        lagged = v_true[max(0, t - 3)]
        truth = _snap(t, (50.0, 350.0), [(x, 200.0)], [(v_true[-1], 0.0)], [10.0])
        probe.world(truth)
        perc = _perc((50.0, 350.0), (_blob(1, (x + 0.2, 200.0), 10.0, (lagged, 0.0)),))
        probe.frame(perc, observation(perc, SPEED), None, "hold", False, truth, truth)
        x += v_true[-1]
    s = probe.finish(truth).summary()
    assert s.frames == 40 and s.matches == 40
    assert s.velocity_lag == 3 and s.track_lag.p50 == 3.0 and s.track_lag.n == 1
    assert s.settle.p50 == 3.0 and s.settle.n == 1 and s.unsettled == 0
    assert s.position_error.max == pytest.approx(0.2)
    assert s.velocity_error_steady.max == pytest.approx(0.0)  # before the bounce, and 15 after
    assert s.velocity_error_after_change.max == pytest.approx(4.0)
    assert not s.collisions


def test_tallies_pool() -> None:
    truth = _snap(0, (100.0, 100.0), [(150.0, 100.0)], [(-5.0, 0.0)], [10.0])
    tallies = []
    for seed in (1, 2):
        probe = PerceptionProbe(seed)
        probe.world(truth)
        perc = _perc((100.0, 100.0), (_blob(1, (150.0, 100.0), 10.0, (0.0, 0.0)),))
        probe.frame(perc, observation(perc, SPEED), 0.0, "global", False, truth, truth)
        after = _snap(1, (100.0, 100.0), [(120.0, 100.0)], [(0.0, 0.0)], [10.0], 1)
        tallies.append(probe.finish(after))
    s = PerceptionErrorTally.pooled(tallies).summary()
    assert s.frames == 2 and s.matches == 2 and s.causes == {"velocity": 2}
    assert [c.seed for c in s.collisions] == [1, 2]


def test_a_rendered_run_reports_small_errors_and_traces_its_collisions() -> None:
    r = run_scenario(TINY, 1, RunConfig(Controller.RULE, mode="pipeline", max_frames=40))
    s = r.perception.summary()
    assert s.frames == 40 and s.matches > 100
    assert s.position_error.p95 is not None and s.position_error.p95 < 1.5
    assert s.contact_error.p50 is not None and abs(s.contact_error.p50) < 1.5
    assert len(s.collisions) == r.collisions + r.wall_collisions
    assert "perception" in r.to_json()


def test_fixes_parse_by_name() -> None:
    assert PerceptionFixes.parse("all") == PerceptionFixes()
    assert PerceptionFixes.parse("none").describe() == "none"
    assert PerceptionFixes().describe() == "manoeuvre,buffer,robot"
    both = PerceptionFixes(robot=False)
    assert PerceptionFixes.parse("buffer, manoeuvre") == both
    with pytest.raises(ValueError, match="unknown fix 'fog'"):
        PerceptionFixes.parse("buffer,fog")
