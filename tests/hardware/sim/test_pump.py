"""SimPump sets the simulated channel's flow through its cross-section: µL/min → ū = Q/A
[µm/s] → [px/frame], the flow the world's cells and robot then feel."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hardware.protocols import Pump, PumpFault
from hardware.sim.flow import PoiseuilleChannel
from hardware.sim.pump import Channel, SimPump, has_channel
from hardware.sim.robot import PRESETS, RollingRobot, Scale
from hardware.sim.scenes import dense_field, flow_channel, vascular_phantom
from hardware.sim.world import World


def test_the_papers_chip_turns_4_8_ul_min_into_400_um_s() -> None:
    chip = Channel(half_width_px=500.0, depth_um=200.0, um_per_px=1.0, dt_s=0.04)  # 1000 µm
    assert chip.area_um2 == pytest.approx(2e5)
    assert chip.mean_speed_um_s(4.8) == pytest.approx(400.0)
    assert chip.mean_speed_px(4.8) == pytest.approx(16.0)  # 400 µm/s · 0.04 s / (1 µm/px)
    assert chip.rate_for_speed(400.0) == pytest.approx(4.8)


def test_set_flow_moves_the_channels_fluid_and_the_robot() -> None:
    world = flow_channel(0).world
    pump = SimPump(world, depth_um=200.0)
    _: Pump = pump  # the twin is a Pump (mypy strict checks it)
    assert has_channel(world)
    assert pump.status().rate_ul_min == 0.0 and not pump.status().running
    axis = np.array([[world.robot.pos[0], world.robot.pos[1]]])
    rate = pump.channel.rate_for_speed(400.0)
    pump.set_flow(rate)
    status = pump.status()
    assert status.ok and status.running and status.rate_ul_min == pytest.approx(rate)
    assert pump.mean_speed_um_s == pytest.approx(400.0)
    u_px = world.flow.velocity(axis)[0]
    mean_px = pump.channel.mean_speed_px(rate)
    assert u_px == pytest.approx([1.5 * mean_px, 0.0])  # the parabola's peak on the axis
    x0 = world.robot.pos[0]
    world.step()  # no field: the robot drifts with c × the local flow
    assert world.robot.pos[0] - x0 == pytest.approx(
        world.robot.params.flow_coupling * 1.5 * mean_px, rel=1e-6
    )
    pump.set_flow(-rate)  # withdrawing: the flow runs backwards
    assert world.flow.velocity(axis)[0][0] == pytest.approx(-1.5 * mean_px)
    pump.stop()
    assert not world.flow.velocity(axis).any() and not pump.status().running


def test_a_phantom_pump_starts_at_the_scenes_flow_and_scales_every_branch() -> None:
    world = vascular_phantom(0).world  # inlet mean 2 px/frame
    pump = SimPump(world)
    assert pump.channel.mean_speed_px(pump.status().rate_ul_min) == pytest.approx(2.0)
    before = world.flow.velocity(world.phantom.samples[::40])  # type: ignore[union-attr]
    pump.set_flow(2 * pump.status().rate_ul_min)
    after = world.flow.velocity(world.phantom.samples[::40])  # type: ignore[union-attr]
    np.testing.assert_allclose(after, 2 * before)


def test_a_straight_poiseuille_channel_is_a_channel_too() -> None:
    p = PRESETS["flow-40hz"]
    robot = RollingRobot(np.array([50.0, 50.0]), 5.0, Scale.for_robot(p.radius_um, 5.0), p)
    flow = PoiseuilleChannel((0.0, 50.0), 0.0, 40.0, 0.0)
    pump = SimPump(World((200, 100), robot, flow=flow), depth_um=50.0)
    assert pump.channel.width_um == pytest.approx(80.0)  # 2 h = 80 px at 1 µm/px (R 5 µm = 5 px)
    pump.set_flow(1.0)
    assert isinstance(pump.world.flow, PoiseuilleChannel)
    assert pump.world.flow.mean_speed == pytest.approx(pump.channel.mean_speed_px(1.0))


def test_refusals_and_faults() -> None:
    with pytest.raises(ValueError, match="no channel"):
        SimPump(dense_field(0).world)
    with pytest.raises(ValueError, match="depth"):
        SimPump(flow_channel(0).world, depth_um=0.0)
    pump = SimPump(flow_channel(0).world)
    with pytest.raises(PumpFault, match="finite"):
        pump.set_flow(math.inf)
    pump.set_flow(0.5)
    pump.dead = True
    with pytest.raises(PumpFault, match="no reply"):
        pump.stop()
    status = pump.status()
    assert not status.ok and status.fault == "simulated pump: no reply" and status.running
    pump.dead = False
    pump.close()
    assert not pump.status().running and pump.closed
    with pytest.raises(PumpFault, match="closed"):
        pump.set_flow(1.0)
