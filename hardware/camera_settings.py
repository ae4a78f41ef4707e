"""Camera settings shared by every camera: checking a change against the camera's limits, and
the default of a camera that has none (a recorded clip, a test double)."""

from __future__ import annotations

import math
from collections.abc import Mapping

from hardware.protocols import CameraSettings, SettingName, SettingRange, UnsupportedSetting

UNITS: dict[SettingName, str] = {
    "exposure_ms": "ms",
    "gain_db": "dB",
    "fps": "Hz",
    "auto_exposure": "on/off",
}


def check_change(
    change: CameraSettings, limits: Mapping[SettingName, SettingRange], camera: str
) -> None:
    """Raise :class:`UnsupportedSetting` for a setting ``camera`` does not have, and
    :class:`ValueError` for a value that is not finite or outside its range; nothing else."""
    for name, value in change.given().items():
        bounds = limits.get(name)
        if bounds is None:
            have = ", ".join(limits) or "none"
            raise UnsupportedSetting(f"{camera} does not support {name} (it has: {have})")
        if isinstance(value, bool):
            continue
        if not math.isfinite(value):
            raise ValueError(f"{name} must be finite, not {value}")
        if not bounds.minimum <= value <= bounds.maximum:
            unit = UNITS[name]
            raise ValueError(
                f"{name} {value:g} {unit} is outside {camera}'s range "
                f"{bounds.minimum:g}..{bounds.maximum:g} {unit}"
            )


class NoSettings:
    """A camera without settings: every change that sets something is refused."""

    def limits(self) -> Mapping[SettingName, SettingRange]:
        return {}

    def settings(self) -> CameraSettings:
        return CameraSettings()

    def configure(self, change: CameraSettings) -> CameraSettings:
        check_change(change, self.limits(), type(self).__name__)
        return self.settings()
