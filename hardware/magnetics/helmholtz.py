"""Helmholtz coil calibration (paper Table S3) and host-side limits.

Each pair is two coaxial N-turn loops of radius R whose centres are H apart.  On its axis, at
distance z from the pair centre, Biot–Savart gives per ampere
    B(z) = μ0 N R² / 2 · [(R² + (z − H/2)²)^(−3/2) + (R² + (z + H/2)²)^(−3/2)],
so at the centre B/I = μ0 N R² / (R² + H²/4)^(3/2) [T/A].  :func:`biot_savart_field` integrates
the loops numerically to check this.  Firmware channel i drives one pair; ``axes`` maps each
channel to a signed image axis ("+x", "-y", ...), so the camera may sit at any right angle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hardware.magnetics.field import peak_axis_field, rotation_axis
from hardware.protocols import FieldCommand

MU0 = 4e-7 * math.pi  # vacuum permeability [T·m/A] (the 2019 value differs by < 1e-9)
AWG24_DIAMETER_M = 0.511e-3
AWG24_OHM_PER_M = 0.0842  # copper at 20 °C


@dataclass(frozen=True, slots=True)
class CoilPair:
    """One Helmholtz-type pair: turns per coil, loop radius R [m], centre separation H [m]."""

    name: str
    turns: int
    radius: float
    separation: float
    mounting: str

    def on_axis_field_per_amp(self, z: ArrayLike) -> NDArray[np.float64]:
        """Axial field per ampere [mT/A] at distance ``z`` [m] from the pair centre."""
        z = np.asarray(z, dtype=np.float64)
        r2, h = self.radius**2, self.separation / 2
        terms = (r2 + (z - h) ** 2) ** -1.5 + (r2 + (z + h) ** 2) ** -1.5
        return 1e3 * MU0 * self.turns * r2 / 2 * terms

    @property
    def center_mT_per_A(self) -> float:
        """Centre field per ampere [mT/A]: μ0 N R² / (R² + H²/4)^(3/2)."""
        return float(self.on_axis_field_per_amp(0.0))

    @property
    def wire_length(self) -> float:
        """Wire in both coils [m] (mean-turn approximation)."""
        return 2 * self.turns * 2 * math.pi * self.radius

    @property
    def resistance(self) -> float:
        """Series resistance of the pair in 24 AWG copper [Ω]."""
        return self.wire_length * AWG24_OHM_PER_M


PAPER_PAIRS: dict[str, CoilPair] = {
    "small": CoilPair("small", 368, 0.026, 0.026, "horizontal"),
    "medium": CoilPair("medium", 368, 0.035, 0.066, "vertical"),
    "large": CoilPair("large", 260, 0.054, 0.084, "vertical"),
}
"""Table S3: 24 AWG copper, turns (368, 368, 260), separation/radius 26/26, 66/35, 84/54 mm."""


def biot_savart_field(
    pair: CoilPair, point: ArrayLike, current: float = 1.0, segments: int = 2000
) -> NDArray[np.float64]:
    """Field [mT] of ``pair`` (axis +z, centred at the origin) at ``point`` [m], by summing
    μ0 I/(4π) dl × r/|r|³ over ``segments`` straight pieces of each N-turn loop."""
    p = np.asarray(point, dtype=np.float64)
    phi = np.linspace(0.0, 2 * math.pi, segments + 1)
    mid = (phi[:-1] + phi[1:]) / 2
    total = np.zeros(3)
    for z0 in (-pair.separation / 2, pair.separation / 2):
        ends = np.stack([np.cos(phi), np.sin(phi), np.full_like(phi, 0.0)], -1) * pair.radius
        ends[:, 2] = z0
        dl = np.diff(ends, axis=0)
        centres = np.stack(
            [pair.radius * np.cos(mid), pair.radius * np.sin(mid), np.full_like(mid, z0)], -1
        )
        r = p - centres
        dist3 = np.linalg.norm(r, axis=1, keepdims=True) ** 3
        total += (np.cross(dl, r) / dist3).sum(axis=0)
    return 1e3 * MU0 * current * pair.turns / (4 * math.pi) * total


_AXES = {"x": 0, "y": 1, "z": 2}


def parse_axis(spec: str) -> tuple[int, float]:
    """``"+x"``/``"-z"``/``"y"`` → (image axis index, sign)."""
    s = spec.strip().lower()
    sign = -1.0 if s.startswith("-") else 1.0
    name = s.lstrip("+-")
    if name not in _AXES:
        raise ValueError(f"axis must be one of ±x, ±y, ±z, got {spec!r}")
    return _AXES[name], sign


@dataclass(frozen=True, slots=True)
class CoilLimits:
    """Host-side limits: per-channel current [A], |B| = B0 + |B_uniform| [mT], f [Hz]."""

    max_current: tuple[float, float, float] = (1.0, 1.0, 1.0)
    max_field: float = 10.0
    max_frequency: float = 100.0


@dataclass(frozen=True, slots=True)
class HelmholtzRig:
    """Three pairs on firmware channels 0..2, the image axis each one drives, and limits."""

    pairs: tuple[CoilPair, CoilPair, CoilPair] = (
        PAPER_PAIRS["medium"],
        PAPER_PAIRS["large"],
        PAPER_PAIRS["small"],
    )
    axes: tuple[str, str, str] = ("+x", "+y", "+z")
    mT_per_A_override: tuple[float, float, float] | None = None
    limits: CoilLimits = field(default_factory=CoilLimits)

    def __post_init__(self) -> None:
        indices = sorted(parse_axis(a)[0] for a in self.axes)
        if indices != [0, 1, 2]:
            raise ValueError(f"axes must use x, y and z once each, got {self.axes}")

    @property
    def mT_per_A(self) -> NDArray[np.float64]:
        """Centre field per ampere of each channel [mT/A] (measured override, else formula)."""
        if self.mT_per_A_override is not None:
            return np.asarray(self.mT_per_A_override, dtype=np.float64)
        return np.array([p.center_mT_per_A for p in self.pairs])

    @property
    def matrix(self) -> NDArray[np.float64]:
        """Signed permutation P with B_channel = P · B_image."""
        p = np.zeros((3, 3))
        for row, spec in enumerate(self.axes):
            col, sign = parse_axis(spec)
            p[row, col] = sign
        return p

    def currents_for(self, field_mT: ArrayLike) -> NDArray[np.float64]:
        """Image-frame field [mT], shape (..., 3) → channel currents [A] (unclamped)."""
        return (np.asarray(field_mT, dtype=np.float64) @ self.matrix.T) / self.mT_per_A

    def field_for(self, currents_A: ArrayLike) -> NDArray[np.float64]:
        """Channel currents [A], shape (..., 3) → image-frame field [mT]."""
        return (np.asarray(currents_A, dtype=np.float64) * self.mT_per_A) @ self.matrix

    def axis_currents(self, command: FieldCommand) -> tuple[float, float, float]:
        """Peak current [A] of the pair driving each image axis (x, y, z) over one rotation,
        for ``command`` as the host sends it (:func:`clamp_command` first): the rotating
        part's peak per axis (:func:`~hardware.magnetics.field.peak_axis_field`) plus the
        uniform offset's magnitude, over that pair's centre field per ampere.  A static field
        gives |I|; off gives zeros."""
        if command.is_off:
            return (0.0, 0.0, 0.0)
        sent = clamp_command(command, self).command
        per_channel = (np.abs(self.matrix) @ peak_axis_field(sent)) / self.mT_per_A
        by_axis = np.abs(self.matrix).T @ per_channel  # channel i → the axis it drives
        return (float(by_axis[0]), float(by_axis[1]), float(by_axis[2]))

    def to_channels(self, command: FieldCommand) -> FieldCommand:
        """Re-express an image-frame command in the channel frame the firmware synthesises.

        The rotation axis maps as n̂' = det(P)·P n̂ (an improper P flips the sense of rotation);
        the rotation phase at t = 0 may differ, which does not matter for rolling.
        """
        p = self.matrix
        n = float(np.linalg.det(p)) * (p @ rotation_axis(command.alpha, command.beta))
        beta = math.acos(max(-1.0, min(1.0, float(n[2]))))
        alpha = math.atan2(float(n[1]), float(n[0])) if abs(math.sin(beta)) > 1e-12 else 0.0
        uniform = command.uniform
        if uniform is not None:
            u = p @ np.asarray(uniform, dtype=np.float64)
            uniform = (float(u[0]), float(u[1]), float(u[2]))
        return FieldCommand(alpha, beta, command.frequency, command.amplitude, uniform)


@dataclass(frozen=True, slots=True)
class ClampResult:
    command: FieldCommand
    reasons: tuple[str, ...]

    @property
    def clamped(self) -> bool:
        return bool(self.reasons)


def clamp_command(command: FieldCommand, rig: HelmholtzRig) -> ClampResult:
    """Clamp every value of an image-frame command to ``rig.limits`` (host-side safety).

    Non-finite values give "off"; f is clipped to [0, f_max]; B0 < 0 to 0; then B0 and the
    uniform field are scaled together until |B| ≤ B_max and every peak channel current
    |B_i|/k_i ≤ I_max,i.
    """
    lim = rig.limits
    values = (command.alpha, command.beta, command.frequency, command.amplitude)
    if not all(math.isfinite(v) for v in (*values, *(command.uniform or ()))):
        return ClampResult(FieldCommand.off(), ("non-finite value",))
    reasons: list[str] = []
    freq = min(max(command.frequency, 0.0), lim.max_frequency)
    if freq != command.frequency:
        reasons.append(f"frequency {command.frequency:g} Hz → {freq:g} Hz")
    b0 = max(command.amplitude, 0.0)
    if b0 != command.amplitude:
        reasons.append("negative amplitude → 0")
    cmd = FieldCommand(command.alpha, command.beta, freq, b0, command.uniform)
    scale = min(1.0, _field_scale(cmd, lim.max_field), _current_scale(cmd, rig))
    if scale < 1.0:
        reasons.append(f"field scaled by {scale:.3f} to respect |B| and current limits")
        u = command.uniform
        uniform = None if u is None else (u[0] * scale, u[1] * scale, u[2] * scale)
        cmd = FieldCommand(cmd.alpha, cmd.beta, freq, b0 * scale, uniform)
    return ClampResult(cmd, tuple(reasons))


def _field_scale(cmd: FieldCommand, max_field: float) -> float:
    peak = cmd.amplitude + math.hypot(*(cmd.uniform or (0.0, 0.0, 0.0)))
    return max_field / peak if peak > max_field else 1.0


def _current_scale(cmd: FieldCommand, rig: HelmholtzRig) -> float:
    channel_peak = np.abs(rig.matrix) @ peak_axis_field(cmd)  # [mT] per channel
    amps = channel_peak / rig.mT_per_A
    limit = np.asarray(rig.limits.max_current, dtype=np.float64)
    over = amps > limit
    return float(np.min(limit[over] / amps[over])) if over.any() else 1.0
