"""``SimPump``: a simulated syringe pump (implements :class:`hardware.protocols.Pump`).

It sets the simulated channel's flow through the channel's cross-section, as a syringe pump
feeding a microfluidic chip does (paper Fig. 8A: a straight channel, 1000 µm wide and 200 µm
deep, fed by two syringe pumps).  The units, from the pump to the world:

* the pump's volumetric rate Q [µL/min]; 1 µL = 10⁹ µm³, so Q [µm³/s] = Q [µL/min] · 10⁹ / 60;
* the channel's cross-section A = w · D [µm²]: the lumen's width w = 2 h · (µm/px) from the
  world's channel (the phantom's inlet vessel, or a :class:`PoiseuilleChannel`), and the
  chip's depth D [µm], which the image does not show (``depth_um``, 200 µm as in the paper);
* the mean (flux-averaged) flow speed ū = Q / A [µm/s];
* in the world's units, ū [px/frame] = ū [µm/s] · Δ [s] / (µm/px), which becomes the flow
  field's mean speed (:mod:`hardware.sim.flow`: 1.5 ū on the axis of the parabolic profile;
  a rolling bead feels ``flow_coupling`` × the local flow, :mod:`hardware.sim.robot`).

With the paper's chip, 4.8 µL/min gives ū = 400 µm/s, the paper's flow (Fig. 7H).  A negative
rate withdraws: the flow runs backwards.  For fault tests, ``dead = True`` makes the pump stop
answering: commands raise :class:`PumpFault` and ``status`` reports the fault.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from hardware.protocols import PumpFault, PumpStatus, mean_flow_speed
from hardware.sim.flow import CentrelineFlow, FlowField, PoiseuilleChannel
from hardware.sim.world import World

__all__ = ["DEFAULT_DEPTH_UM", "Channel", "SimPump", "has_channel"]

#: The paper's chip depth [µm] (Materials and Methods: channels 1000 µm wide, 200 µm deep).
DEFAULT_DEPTH_UM = 200.0
UL_TO_UM3 = 1e9  # 1 µL = 1 mm³ = 10⁹ µm³


@dataclass(frozen=True, slots=True)
class Channel:
    """A channel's cross-section: half-width h [px] at ``um_per_px`` [µm/px], depth D [µm],
    and the frame period Δ [s] of the world it lives in."""

    half_width_px: float
    depth_um: float
    um_per_px: float
    dt_s: float

    @property
    def width_um(self) -> float:
        return 2.0 * self.half_width_px * self.um_per_px

    @property
    def area_um2(self) -> float:
        """Cross-section A = w · D [µm²]."""
        return self.width_um * self.depth_um

    def mean_speed_um_s(self, ul_per_min: float) -> float:
        """ū = Q / A [µm/s] for a rate Q [µL/min]."""
        return mean_flow_speed(ul_per_min, self.area_um2)

    def mean_speed_px(self, ul_per_min: float) -> float:
        """ū [px/frame] for a rate Q [µL/min]."""
        return self.mean_speed_um_s(ul_per_min) * self.dt_s / self.um_per_px

    def rate_for_speed(self, um_per_s: float) -> float:
        """The rate Q [µL/min] that gives a mean flow speed ``um_per_s`` [µm/s]."""
        return um_per_s * self.area_um2 * 60.0 / UL_TO_UM3


def has_channel(world: World) -> bool:
    """Whether ``world`` has a channel a pump can feed (a phantom, or a straight channel)."""
    return world.phantom is not None or isinstance(world.flow, PoiseuilleChannel)


class SimPump:
    """A pump feeding the channel of ``world``; see the module docstring for the units."""

    def __init__(self, world: World, depth_um: float = DEFAULT_DEPTH_UM) -> None:
        if not (math.isfinite(depth_um) and depth_um > 0):
            raise ValueError(f"channel depth must be a positive number of µm, not {depth_um}")
        self.world = world
        half_width, mean_px, self._flow_for = _channel_of(world)
        self._unit_flow = self._flow_for(1.0)
        scale = world.robot.scale
        self.channel = Channel(half_width, depth_um, scale.um_per_px, scale.dt_s)
        self._rate = mean_px * scale.um_per_px / scale.dt_s * self.channel.area_um2 * 60.0
        self._rate /= UL_TO_UM3  # the flow the scene started with, as a rate [µL/min]
        self.dead = False
        self.closed = False
        self.stop_count = 0

    def set_flow(self, ul_per_min: float) -> None:
        self._check()
        if not math.isfinite(ul_per_min):
            raise PumpFault(f"flow rate must be a finite number of µL/min, not {ul_per_min}")
        flow = self._flow_for(self.channel.mean_speed_px(ul_per_min))
        with self.world.lock:
            self.world.flow = flow
        self._rate = float(ul_per_min)

    def stop(self) -> None:
        self.stop_count += 1
        self.set_flow(0.0)

    def status(self) -> PumpStatus:
        running = self._rate != 0.0
        if self.dead:
            return PumpStatus(self._rate, running, ok=False, fault="simulated pump: no reply")
        return PumpStatus(self._rate, running)

    def close(self) -> None:
        """Stop (best effort) and refuse further commands."""
        if self.closed:
            return
        try:
            if not self.dead:
                self.stop()
        finally:
            self.closed = True

    @property
    def mean_speed_um_s(self) -> float:
        """The channel's mean flow speed ū [µm/s] now."""
        return self.channel.mean_speed_um_s(self._rate)

    def profile(self, point: tuple[float, float]) -> float:
        """φ at an image point [px]: the local flow speed over the mean ū [-] (1.5 on the axis
        of a plane-Poiseuille channel), read off the channel's flow at ū = 1."""
        return float(np.hypot(*self._unit_flow.velocity(np.array([point], dtype=float))[0]))

    def _check(self) -> None:
        if self.closed:
            raise PumpFault("simulated pump closed")
        if self.dead:
            raise PumpFault("simulated pump: no reply")


FlowFor = Callable[[float], FlowField]


def _channel_of(world: World) -> tuple[float, float, FlowFor]:
    """The channel's half-width [px], its mean flow speed now [px/frame], and how to build its
    flow for a mean speed [px/frame]; ValueError when the world has no channel."""
    phantom, flow = world.phantom, world.flow
    if phantom is not None:
        inlet = phantom.branches[0]
        now = float(flow.mean_speed[0]) / inlet.relative_speed if isinstance(
            flow, CentrelineFlow) else 0.0  # fmt: skip
        return inlet.half_width, now, phantom.flow
    if isinstance(flow, PoiseuilleChannel):
        return flow.half_width, flow.mean_speed, lambda u: dataclasses.replace(flow, mean_speed=u)
    raise ValueError("this world has no channel to pump through (a phantom or a straight channel)")
