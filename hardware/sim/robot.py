"""Rolling Janus microrobot driven by a rotating field (paper "Experimental Setup", Algorithm 2).

Rolling model
-------------
``v_roll = κ · 2πR · f_eff`` [µm/s], with κ the wall-coupling (slip) coefficient (the paper's
α in ``v_roll = α(2πRf)``; renamed to avoid clashing with the field azimuth α).  Below the
step-out frequency f_so the bead follows the field (f_eff = f).  Above it the magnetic torque
can no longer balance viscous drag and the bead slips (asynchronous regime).  The mean
rotation rate then follows the Adler equation φ̇ = ω − ω_so sin φ:
``f_eff = f − sqrt(f² − f_so²)``, continuous at f_so and dropping steeply above it (paper
Fig. 8D).  The rolling direction is perpendicular to the in-plane rotation axis,
θ = α − π/2 (:attr:`FieldCommand.heading`); a tilted axis (β ≠ π/2) rolls at ``|sin β|``
of the speed.  Zero amplitude or zero frequency means no rolling.

Net velocity (vector form of the paper's ``V_net = v_roll − u_flow``)::

    V = v_roll · ĥ + c · u(p) + Brownian noise

``u(p)`` is the depth-averaged flow at the robot [µm/s]; ``c`` (``flow_coupling``) is the
fraction of it that advects a bead rolling on the channel floor.  For a bead of radius R on
the floor of a channel of depth D the undisturbed fluid at the bead centre moves at
``6 (R/D)(1 − R/D) ū`` (parabolic profile across depth); for R = 5 µm, D = 200 µm that is
0.146 ū.  Wall hindrance (lubrication drag near contact) slows the bead further; the paper's
flow data fix the product: up- and downstream speeds of 62 and 164 µm/s at 40 Hz in
ū ≈ 400 µm/s give ``v_roll = (62 + 164)/2 = 113`` µm/s and ``c ū = (164 − 62)/2 = 51`` µm/s,
so c = 0.1275 (a hindrance factor of 0.87 on top of the 0.146 depth profile).

Presets (:data:`PRESETS`) — the paper's experiments disagree on κ, so each condition has one:

* ``no-flow-35hz`` (default): 10 µm bead among obstacles at 35 Hz, 65 µm/s → κ = 0.0591.
* ``flow-40hz``: 10 µm bead in ≈400 µm/s flow at 40 Hz, v_roll = 113 µm/s → κ = 0.0899.
* ``characterisation``: Fig. 8D, ≈130 µm/s reached at step-out (≈60 Hz) → κ = 0.0690.

All presets use f_so = 60 Hz (Fig. 8D, "synchronous below ~60 Hz").  Brownian diffusion
defaults to 0; Stokes–Einstein for a 5 µm-radius sphere in water at 25 °C gives
D ≈ 0.044 µm²/s (negligible at 25 fps, but available for noise studies).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from hardware.protocols import FieldCommand
from hardware.sim.disks import Disks

FloatArray = NDArray[np.float64]

__all__ = [
    "PRESETS",
    "RollingParams",
    "RollingRobot",
    "Scale",
    "frequency_for_speed",
    "push_out_of_disks",
    "rolling_speed",
]

#: Fraction of the depth-averaged flow that advects a bead rolling on the floor (see above).
FLOW_COUPLING = (164.0 - 62.0) / 2.0 / 400.0
#: Stokes–Einstein diffusion of a 5 µm-radius sphere in water at 25 °C [µm²/s].
D_STOKES_EINSTEIN_5UM = 1.380649e-23 * 298.15 / (6 * math.pi * 0.89e-3 * 5e-6) * 1e12


@dataclass(frozen=True, slots=True)
class RollingParams:
    """Rolling-model parameters in physical units (µm, Hz, µm²/s)."""

    radius_um: float = 5.0
    kappa: float = 65.0 / (2 * math.pi * 5.0 * 35.0)
    step_out_hz: float = 60.0
    flow_coupling: float = FLOW_COUPLING
    diffusion_um2_s: float = 0.0


PRESETS: dict[str, RollingParams] = {
    "no-flow-35hz": RollingParams(),
    "flow-40hz": RollingParams(kappa=(164.0 + 62.0) / 2.0 / (2 * math.pi * 5.0 * 40.0)),
    "characterisation": RollingParams(kappa=130.0 / (2 * math.pi * 5.0 * 60.0)),
}


def rolling_speed(params: RollingParams, frequency_hz: float) -> float:
    """Rolling speed through the fluid v_roll [µm/s] at field frequency f [Hz] (Adler step-out)."""
    f = abs(frequency_hz)
    fso = params.step_out_hz
    f_eff = f if f <= fso else f - math.sqrt(f * f - fso * fso)
    return params.kappa * 2.0 * math.pi * params.radius_um * f_eff


def frequency_for_speed(params: RollingParams, speed_um_s: float) -> float:
    """Synchronous-branch frequency [Hz] giving ``speed_um_s``; ValueError above the maximum."""
    f = speed_um_s / (params.kappa * 2.0 * math.pi * params.radius_um)
    if f < 0 or f > params.step_out_hz * (1 + 1e-12):
        top = rolling_speed(params, params.step_out_hz)
        raise ValueError(f"speed {speed_um_s:.1f} µm/s outside [0, {top:.1f}] (step-out)")
    return f


@dataclass(frozen=True, slots=True)
class Scale:
    """Image scale [µm/px] and frame period Δ [s] (25 fps → 0.04 s)."""

    um_per_px: float
    dt_s: float = 0.04

    @classmethod
    def for_robot(cls, radius_um: float, radius_px: float, dt_s: float = 0.04) -> Scale:
        """Scale at which a bead of ``radius_um`` appears ``radius_px`` wide (radius)."""
        return cls(radius_um / radius_px, dt_s)

    def to_px_per_frame(self, um_per_s: float) -> float:
        return um_per_s * self.dt_s / self.um_per_px

    def to_um_per_s(self, px_per_frame: float) -> float:
        return px_per_frame * self.um_per_px / self.dt_s


@dataclass
class RollingRobot:
    """Robot state in image pixels; moved by :class:`hardware.sim.world.World`."""

    pos: FloatArray
    radius_px: float
    scale: Scale
    params: RollingParams = field(default_factory=RollingParams)
    command: FieldCommand = field(default_factory=FieldCommand.off)
    vel: FloatArray = field(default_factory=lambda: np.zeros(2))

    def __post_init__(self) -> None:
        self.pos = np.asarray(self.pos, dtype=np.float64).reshape(2).copy()
        self.vel = np.asarray(self.vel, dtype=np.float64).reshape(2).copy()

    def roll_velocity(self) -> FloatArray:
        """v_roll · ĥ [px/frame] implied by the current field command."""
        cmd = self.command
        if cmd.amplitude == 0.0 or cmd.frequency == 0.0:
            return np.zeros(2)
        v = rolling_speed(self.params, cmd.frequency) * abs(math.sin(cmd.beta))
        v_px = self.scale.to_px_per_frame(v)
        h = cmd.heading
        return np.array([v_px * math.cos(h), v_px * math.sin(h)])

    def net_velocity(self, flow_u: FloatArray) -> FloatArray:
        """V = v_roll ĥ + c·u [px/frame] for the local flow ``flow_u`` [px/frame]."""
        return self.roll_velocity() + self.params.flow_coupling * np.asarray(flow_u, float)

    def brownian(self, rng: np.random.Generator, frames: float) -> FloatArray:
        """Brownian displacement [px] over ``frames`` frames: N(0, 2Dt) per axis."""
        d = self.params.diffusion_um2_s
        if d <= 0.0:
            return np.zeros(2)
        sigma_um = math.sqrt(2.0 * d * frames * self.scale.dt_s)
        return rng.normal(0.0, sigma_um / self.scale.um_per_px, size=2)


def push_out_of_disks(
    pos: FloatArray, radius: float, disks: Disks, iterations: int = 3
) -> set[int]:
    """Move ``pos`` (in place) out of every overlapping disk; return indices touched.

    Obstacles are not pushed (the robot is light and the cells are advected by the fluid).
    A few Gauss–Seidel passes settle a robot squeezed between two disks.
    """
    touched: set[int] = set()
    if disks.n == 0:
        return touched
    for _ in range(iterations):
        delta = pos[None, :] - disks.pos
        dist = np.hypot(delta[:, 0], delta[:, 1])
        depth = disks.radius + radius - dist
        hit = np.flatnonzero(depth > 1e-9)
        if len(hit) == 0:
            break
        k = int(hit[np.argmax(depth[hit])])
        touched.update(int(i) for i in hit)
        n = delta[k] / dist[k] if dist[k] > 1e-12 else np.array([1.0, 0.0])
        pos += n * depth[k]
    return touched
