"""Janus-bead measurement on frames of the simulated microscope (hardware.sim.render)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from backend.vision import Perceiver, PerceptionConfig, RobotConfig, RobotState
from backend.vision.robot_measure import cap_candidates, learn
from hardware.protocols import Frame
from hardware.sim.render import Renderer
from hardware.sim.scenes import dense_field
from hardware.sim.world import WorldSnapshot

FRAMES = 40
ROBOT_V = np.array([6.0, 2.0])  # [px/frame]


def _field() -> tuple[WorldSnapshot, Renderer]:
    scene = dense_field(0)
    return scene.world.snapshot(), Renderer.for_world(scene.world)


def _snap(base: WorldSnapshot, t: int) -> WorldSnapshot:
    """Robot rolling across the field; cell 0 rides on it (overlapping) during ``OVERLAP``,
    cell 1 touches it from the other side; the cap turns 3° per frame."""
    robot = np.array([600.3, 700.6]) + ROBOT_V * t
    pos = base.obstacle_pos.copy()
    radius = base.obstacle_radius.copy()
    radius[:2] = (40.0, 25.0)
    inset = max(-20.0, 45.0 - 4.5 * abs(t - 20))  # overlap depth [px]: ramps in, then out
    pos[0] = robot + np.array([0.0, 65.0 - inset])
    pos[1] = robot + np.array([0.0, -50.0])
    far = np.hypot(*(base.obstacle_pos - robot).T) > 150.0
    far[:2] = True
    alpha = math.radians(3.0 * t)
    return replace(
        base,
        frame=t,
        robot_pos=robot,
        obstacle_pos=pos[far],
        obstacle_radius=radius[far],
        obstacle_vel=base.obstacle_vel[far],
        obstacle_static=base.obstacle_static[far],
        command=replace(base.command, alpha=alpha),
    )


@pytest.mark.parametrize("alpha_deg", [0.0, 63.0, 135.0, 222.0, 300.0])
def test_cap_gives_the_bead_centre(alpha_deg: float) -> None:
    base, renderer = _field()
    snap = replace(
        base,
        robot_pos=np.array([420.4, 380.7]),
        command=replace(base.command, alpha=math.radians(alpha_deg)),
    )
    gray = renderer.render(snap)[:, :, 0]
    origin = (340, 300)
    roi = gray[300:460, 340:500]
    model = learn(roi, origin, (425.0, 375.0), 25.0)
    assert model is not None
    assert model.area == pytest.approx(0.5 * math.pi * 25.0**2, rel=0.2)
    (cand,) = cap_candidates(roi, origin, model.threshold, 25.0, (0.5 * model.area, 2 * model.area))
    assert math.hypot(cand.center[0] - 420.4, cand.center[1] - 380.7) < 1.0
    turn = math.degrees(math.atan2(cand.axis[1], cand.axis[0])) - alpha_deg
    assert abs((turn + 180.0) % 360.0 - 180.0) < 8.0  # the cap axis faces α


def test_uniform_dark_bead_is_not_taken_for_a_janus_bead() -> None:
    gray = np.full((100, 100), 200, np.uint8)
    yy, xx = np.mgrid[0:100, 0:100]
    gray[np.hypot(xx - 50, yy - 50) <= 20] = 40
    gray[(np.hypot(xx - 50, yy - 50) <= 20) & (xx >= 50)] = 15
    assert learn(gray, (0, 0), (50.0, 50.0), 20.0) is None


def test_robot_tracked_while_a_cell_overlaps_it() -> None:
    base, renderer = _field()
    perceiver = Perceiver(PerceptionConfig(robot=RobotConfig(radius=25.0)))
    overlapped = 0
    for t in range(FRAMES):
        snap = _snap(base, t)
        if t == 0:
            perceiver.select_robot((float(snap.robot_pos[0]), float(snap.robot_pos[1])))
        gap = np.hypot(*(snap.obstacle_pos[0] - snap.robot_pos)) - 40.0 - 25.0
        overlapped += gap < 0
        out = perceiver.process(Frame(renderer.render(snap), snap.t, t))
        r = out.robot
        assert r.state is RobotState.TRACKING, f"frame {t}"
        assert r.measured, f"frame {t}"
        assert r.position is not None
        err = math.hypot(r.position[0] - snap.robot_pos[0], r.position[1] - snap.robot_pos[1])
        assert err < 3.0, f"frame {t}: {err:.2f} px"
        for ob in out.obstacles:  # the robot never becomes an obstacle
            assert math.hypot(*np.subtract(ob.center, snap.robot_pos)) > 10.0
    assert overlapped >= 15
    vx, vy = r.window_velocity
    assert math.hypot(vx - ROBOT_V[0], vy - ROBOT_V[1]) < 0.3


def test_dropped_frames_keep_velocity_per_camera_frame() -> None:
    # a loop slower than the camera sees every 1st–6th frame: the trackers step by the
    # sequence gap, so the robot stays tracked and its velocity stays in [px/frame]
    base, renderer = _field()
    perceiver = Perceiver(PerceptionConfig(robot=RobotConfig(radius=25.0)))
    seqs = np.cumsum([0, 1, 3, 5, 2, 6, 4, 1, 6, 3, 5, 2, 4])
    for k, t in enumerate(seqs):
        snap = _snap(base, int(t))
        if k == 0:
            perceiver.select_robot((float(snap.robot_pos[0]), float(snap.robot_pos[1])))
        r = perceiver.process(Frame(renderer.render(snap), snap.t, int(t))).robot
        assert r.state is RobotState.TRACKING and r.measured, f"seq {t}"
    assert r.velocity is not None and r.position is not None
    assert math.hypot(*(np.subtract(r.velocity, ROBOT_V))) < 0.5
    assert math.hypot(*(np.subtract(r.window_velocity, ROBOT_V))) < 0.3
    assert math.hypot(*(np.subtract(r.position, snap.robot_pos))) < 3.0
