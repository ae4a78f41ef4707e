"""Rotating-field synthesis (paper Eq. S14, ``eq:B_original``; Algorithm 2).

B(t) = B0 [−cosβ cosα cosωt + sinα sinωt, −cosβ sinα cosωt − cosα sinωt, sinβ cosωt]ᵀ [mT]
rotates about n̂ = [cosα sinβ, sinα sinβ, cosβ]ᵀ with |B| = B0 and B·n̂ = 0 for all t.
Planar rolling uses β = π/2 and α = θ + π/2 for an image-plane heading θ.  The firmware
evaluates the same expression at ≥ 1 kHz; the host only sends the parameters.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hardware.protocols import FieldCommand

PLANAR_BETA = math.pi / 2


def rotation_axis(alpha: float, beta: float) -> NDArray[np.float64]:
    """Unit rotation axis n̂ for azimuth α and tilt β [rad]."""
    return np.array(
        [math.cos(alpha) * math.sin(beta), math.sin(alpha) * math.sin(beta), math.cos(beta)]
    )


def rotating_field(
    t: ArrayLike, alpha: float, beta: float, omega: float, b0: float
) -> NDArray[np.float64]:
    """B(t) [mT] of ``eq:B_original``; ``t`` [s] of any shape → array of shape (*t.shape, 3)."""
    wt = omega * np.asarray(t, dtype=np.float64)
    c, s = np.cos(wt), np.sin(wt)
    ca, sa, cb, sb = math.cos(alpha), math.sin(alpha), math.cos(beta), math.sin(beta)
    bx = -cb * ca * c + sa * s
    by = -cb * sa * c - ca * s
    bz = sb * c
    return b0 * np.stack([bx, by, bz], axis=-1)


def command_field(command: FieldCommand, t: ArrayLike) -> NDArray[np.float64]:
    """Field [mT] a :class:`FieldCommand` asks for at times ``t`` [s], uniform offset included."""
    omega = 2.0 * math.pi * command.frequency
    field = rotating_field(t, command.alpha, command.beta, omega, command.amplitude)
    if command.uniform is not None:
        field = field + np.asarray(command.uniform, dtype=np.float64)
    return field


def alpha_for_heading(heading: float) -> float:
    """Rotation-axis azimuth α = θ + π/2 [rad] that rolls the robot toward heading θ [rad]."""
    return math.remainder(heading + math.pi / 2, 2.0 * math.pi)


def planar_roll(heading: float, frequency: float, amplitude: float) -> FieldCommand:
    """Planar rolling command (β = π/2) toward image-plane heading θ [rad] at f [Hz], B0 [mT]."""
    return FieldCommand(
        alpha=alpha_for_heading(heading),
        beta=PLANAR_BETA,
        frequency=frequency,
        amplitude=amplitude,
    )


def peak_axis_field(command: FieldCommand) -> NDArray[np.float64]:
    """Peak |B_i| per axis [mT] over one rotation (rotating part plus uniform offset)."""
    ca, sa = math.cos(command.alpha), math.sin(command.alpha)
    cb, sb = math.cos(command.beta), math.sin(command.beta)
    rotating = abs(command.amplitude) * np.array(
        [math.hypot(cb * ca, sa), math.hypot(cb * sa, ca), abs(sb)]
    )
    uniform = np.abs(np.asarray(command.uniform or (0.0, 0.0, 0.0), dtype=np.float64))
    return rotating + uniform
