"""Rolling model: paper speeds, step-out curve, heading, flow advection, Brownian noise."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hardware.protocols import FieldCommand
from hardware.sim.disks import Disks
from hardware.sim.flow import UniformFlow
from hardware.sim.robot import (
    PRESETS,
    RollingParams,
    RollingRobot,
    Scale,
    frequency_for_speed,
    push_out_of_disks,
    rolling_speed,
)
from hardware.sim.world import World

UM_PER_PX = 0.5
SCALE = Scale(UM_PER_PX)


def _world(params: RollingParams, flow_um_s: float = 0.0, diffusion: float = 0.0) -> World:
    p = RollingParams(params.radius_um, params.kappa, params.step_out_hz, params.flow_coupling,
                      diffusion)  # fmt: skip
    robot = RollingRobot(np.array([5000.0, 5000.0]), 10.0, SCALE, p)
    u = SCALE.to_px_per_frame(flow_um_s)
    return World((10000, 10000), robot, flow=UniformFlow((u, 0.0)), seed=1)


def _measured_speed_um_s(world: World, cmd: FieldCommand, frames: int = 50) -> float:
    """Signed net speed along +x [µm/s], measured from the simulated trajectory."""
    world.apply(cmd)
    x0 = world.robot.pos[0]
    for _ in range(frames):
        world.step()
    return SCALE.to_um_per_s((world.robot.pos[0] - x0) / frames)


def test_no_flow_preset_reproduces_65_um_s_at_35_hz() -> None:
    w = _world(PRESETS["no-flow-35hz"])
    v = _measured_speed_um_s(w, FieldCommand.roll_toward(0.0, 35.0, 5.0))
    assert v == pytest.approx(65.0, rel=0.05)


def test_flow_preset_reproduces_upstream_and_downstream_speeds() -> None:
    # Flow along +x at 400 µm/s; upstream = rolling toward −x.
    up = _measured_speed_um_s(
        _world(PRESETS["flow-40hz"], 400.0), FieldCommand.roll_toward(math.pi, 40.0, 5.0)
    )
    down = _measured_speed_um_s(
        _world(PRESETS["flow-40hz"], 400.0), FieldCommand.roll_toward(0.0, 40.0, 5.0)
    )
    assert -up == pytest.approx(62.0, rel=0.05)
    assert down == pytest.approx(164.0, rel=0.05)


def test_characterisation_preset_reaches_130_um_s_at_step_out() -> None:
    p = PRESETS["characterisation"]
    assert rolling_speed(p, p.step_out_hz) == pytest.approx(130.0, rel=0.05)


def test_robot_with_field_off_drifts_with_documented_coupling() -> None:
    p = PRESETS["flow-40hz"]
    v = _measured_speed_um_s(_world(p, 400.0), FieldCommand(frequency=0.0, amplitude=5.0))
    assert v == pytest.approx(p.flow_coupling * 400.0, rel=1e-9)
    assert v == pytest.approx(51.0, rel=0.05)


def test_step_out_curve_linear_then_sharp_drop() -> None:
    p = PRESETS["characterisation"]
    f = np.linspace(1.0, 120.0, 240)
    v = np.array([rolling_speed(p, x) for x in f])
    sync = f <= p.step_out_hz
    np.testing.assert_allclose(v[sync] / f[sync], v[0] / f[0], rtol=1e-12)  # linear
    assert np.all(np.diff(v[~sync]) < 0)  # monotone drop in the asynchronous regime
    assert rolling_speed(p, 1.2 * p.step_out_hz) < 0.6 * rolling_speed(p, p.step_out_hz)
    peak = v.argmax()
    assert f[peak] == pytest.approx(p.step_out_hz, abs=0.6)


def test_frequency_for_speed_inverts_synchronous_branch_and_rejects_too_fast() -> None:
    p = PRESETS["no-flow-35hz"]
    assert rolling_speed(p, frequency_for_speed(p, 40.0)) == pytest.approx(40.0)
    with pytest.raises(ValueError):
        frequency_for_speed(p, 10 * rolling_speed(p, p.step_out_hz))


@settings(max_examples=30, deadline=None)
@given(theta=st.floats(-math.pi, math.pi), f=st.floats(5.0, 55.0))
def test_heading_follows_alpha_minus_half_pi(theta: float, f: float) -> None:
    robot = RollingRobot(np.zeros(2), 5.0, SCALE, PRESETS["no-flow-35hz"])
    robot.command = FieldCommand(alpha=theta + math.pi / 2, frequency=f, amplitude=5.0)
    v = robot.roll_velocity()
    err = math.atan2(v[1], v[0]) - theta
    assert abs(math.atan2(math.sin(err), math.cos(err))) < 1e-9
    speed = SCALE.to_um_per_s(float(np.hypot(*v)))
    assert speed == pytest.approx(rolling_speed(robot.params, f))


def test_zero_amplitude_or_off_does_not_roll() -> None:
    robot = RollingRobot(np.zeros(2), 5.0, SCALE)
    robot.command = FieldCommand(alpha=1.0, frequency=30.0, amplitude=0.0)
    assert not np.any(robot.roll_velocity())
    robot.command = FieldCommand.off()
    assert not np.any(robot.roll_velocity())


def test_brownian_noise_has_stokes_einstein_variance() -> None:
    d = 4.0  # µm²/s, exaggerated so the test is sharp
    w = _world(PRESETS["no-flow-35hz"], diffusion=d)
    w.apply(FieldCommand.off())
    steps = np.array([w.step().robot_vel for _ in range(4000)]) * UM_PER_PX  # µm per frame
    var = steps.var(axis=0)
    np.testing.assert_allclose(var, 2 * d * SCALE.dt_s, rtol=0.1)


def test_push_out_of_disks_resolves_overlap() -> None:
    disks = Disks(np.array([[0.0, 0.0], [30.0, 0.0]]), np.zeros((2, 2)), np.array([10.0, 10.0]),
                  np.zeros(2, dtype=bool))  # fmt: skip
    pos = np.array([12.0, 0.5])
    touched = push_out_of_disks(pos, 5.0, disks)
    assert touched == {0}
    gaps = np.hypot(*(disks.pos - pos).T) - 15.0
    assert gaps.min() > -1e-6
