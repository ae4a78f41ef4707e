"""Device protocols (cf. bluesky/ophyd-async): code depends on these, never on a concrete class.

Every protocol has a simulated implementation under :mod:`hardware.sim` and real ones beside it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Literal, Protocol, runtime_checkable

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


#: A camera setting by its REST name: exposure [ms], gain [dB], frame rate [Hz], and the
#: camera's own continuous auto-exposure (on/off).
SettingName = Literal["exposure_ms", "gain_db", "fps", "auto_exposure"]
SETTING_NAMES: tuple[SettingName, ...] = ("exposure_ms", "gain_db", "fps", "auto_exposure")


class UnsupportedSetting(ValueError):
    """The camera has no such setting (a request for it is refused, never ignored)."""


@dataclass(frozen=True, slots=True)
class SettingRange:
    """What a camera accepts for one setting, in the setting's unit (0..1 for on/off)."""

    minimum: float
    maximum: float


@dataclass(frozen=True, slots=True)
class CameraSettings:
    """Sensor settings (issue #17): exposure [ms], gain [dB], frame rate [Hz] and the camera's
    own auto-exposure.  As a change, None leaves a setting as it is; as read back from a
    camera, None means the camera does not have it."""

    exposure_ms: float | None = None
    gain_db: float | None = None
    fps: float | None = None
    auto_exposure: bool | None = None

    def given(self) -> dict[SettingName, float | bool]:
        """The settings that are not None, by name."""
        values = {name: getattr(self, name) for name in SETTING_NAMES}
        return {name: v for name, v in values.items() if v is not None}


class CameraControls(Protocol):
    """A camera's settings.  ``limits`` names the ones it has (and their ranges),
    ``settings`` reads them back, and ``configure`` applies a change (from any thread) or
    raises :class:`UnsupportedSetting` (a setting it does not have) or :class:`ValueError`
    (out of range, not finite) before it changes anything."""

    def limits(self) -> Mapping[SettingName, SettingRange]: ...

    def settings(self) -> CameraSettings: ...

    def configure(self, change: CameraSettings) -> CameraSettings: ...


@runtime_checkable
class Camera(CameraControls, Protocol):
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


class PumpFault(DeviceFault):
    """The pump refused a command, raised an alarm or stopped answering (the reason says
    which); a pump that does not answer raises this after its reply timeout, never hangs."""


@dataclass(frozen=True, slots=True)
class PumpStatus:
    """What a pump reports: the set flow rate [µL/min] (signed: > 0 infuses, < 0 withdraws),
    whether it is pumping, and ``ok`` False with the ``fault`` reason when it is in alarm or
    does not answer (then ``rate_ul_min`` and ``running`` are the last known values)."""

    rate_ul_min: float
    running: bool
    ok: bool = True
    fault: str | None = None


@runtime_checkable
class Pump(Protocol):
    """A syringe pump setting the channel's flow.  ``set_flow`` sets the rate [µL/min] and
    pumps (0 stops), ``stop`` stops at once; both raise :class:`PumpFault`.  ``status`` never
    raises: a fault is ``ok=False`` with its reason.  Calls may block for the pump's reply
    timeout, so the backend makes them on a thread of its own."""

    def set_flow(self, ul_per_min: float) -> None: ...

    def stop(self) -> None: ...

    def status(self) -> PumpStatus: ...

    def close(self) -> None: ...


def mean_flow_speed(ul_per_min: float, area_um2: float) -> float:
    """The mean flow speed ū = Q / A [µm/s] that a rate Q [µL/min] drives through a channel
    of cross-section A [µm²] (1 µL = 10⁹ µm³)."""
    return ul_per_min * 1e9 / 60.0 / area_um2
