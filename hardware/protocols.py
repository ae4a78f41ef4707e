"""Device protocols (cf. bluesky/ophyd-async): code depends on these, never on a concrete class.

Every protocol has a simulated implementation under :mod:`hardware.sim` and real ones beside it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray


class CameraTimeout(TimeoutError):
    """No frame arrived within the requested timeout."""


class DeviceFault(RuntimeError):
    """A device stopped working (unplugged serial port, dead camera, firmware fault)."""


@dataclass(frozen=True, slots=True)
class Frame:
    """One camera frame: BGR uint8 image (H, W, 3), capture time [s, monotonic], sequence no."""

    image: NDArray[np.uint8]
    t_capture: float
    seq: int


@runtime_checkable
class Camera(Protocol):
    """A frame source.  ``read`` returns the newest frame or raises :class:`CameraTimeout`."""

    def read(self, timeout: float) -> Frame: ...

    def close(self) -> None: ...


@dataclass(frozen=True, slots=True)
class FieldCommand:
    """Rotating-field parameters sent to the coils (paper Eq. S14 / Algorithm 2).

    ``alpha`` is the rotation-axis azimuth in the image plane [rad] (from +x toward +y),
    ``beta`` its tilt from +z [rad] (π/2 for planar rolling), ``frequency`` [Hz] and
    ``amplitude`` B0 [mT].  ``uniform`` is an optional static field (Bx, By, Bz) [mT].
    A command with zero amplitude and no uniform field is "off".
    """

    alpha: float = 0.0
    beta: float = math.pi / 2
    frequency: float = 0.0
    amplitude: float = 0.0
    uniform: tuple[float, float, float] | None = None

    @classmethod
    def off(cls) -> FieldCommand:
        return cls()

    @classmethod
    def roll_toward(cls, heading: float, frequency: float, amplitude: float) -> FieldCommand:
        """Planar rolling toward image-plane bearing ``heading`` [rad]: α = θ + π/2, β = π/2."""
        return cls(
            alpha=heading + math.pi / 2, beta=math.pi / 2, frequency=frequency, amplitude=amplitude
        )

    @property
    def is_off(self) -> bool:
        no_uniform = self.uniform is None or not any(self.uniform)
        return no_uniform and (self.amplitude == 0.0 or self.frequency == 0.0)

    @property
    def heading(self) -> float:
        """Rolling direction in the image plane [rad] implied by the axis azimuth (θ = α − π/2)."""
        return self.alpha - math.pi / 2


@runtime_checkable
class CoilDriver(Protocol):
    """Helmholtz coil output.  ``zero`` must always succeed or raise :class:`DeviceFault`."""

    def apply(self, command: FieldCommand) -> None: ...

    def zero(self) -> None: ...

    def close(self) -> None: ...
