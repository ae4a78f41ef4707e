"""The rig configuration: one TOML file loaded through pydantic-settings.

Sections ``[camera]``, ``[serial]``, ``[calibration]``, ``[limits]``, ``[optics]`` and
``[segmentation]``; see
``hardware/rig.example.toml`` for the paper's rig.  Environment variables override the file:
``PARKOUR_RIG_SERIAL__PORT=/dev/ttyACM1``.  ``PARKOUR_RIG_CONFIG`` names the file.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator
from pydantic_settings import (
    BaseSettings,
    PydanticBaseSettingsSource,
    SettingsConfigDict,
    TomlConfigSettingsSource,
)

from hardware.magnetics.helmholtz import PAPER_PAIRS, CoilLimits, CoilPair, HelmholtzRig, parse_axis

if TYPE_CHECKING:
    from hardware.coils.arduino import ArduinoCoils, LinkTiming
    from hardware.protocols import Camera, Pump

ENV_FILE_VAR = "PARKOUR_RIG_CONFIG"
EXAMPLE = Path(__file__).with_name("rig.example.toml")
Vec3 = tuple[float, float, float]


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class CameraConfig(_Section):
    kind: Literal["opencv", "file", "spinnaker"] = "opencv"
    source: str = "0"  # device index or URL (opencv), video path (file), serial (spinnaker)
    width: int | None = Field(default=None, gt=0)  # [px]
    height: int | None = Field(default=None, gt=0)  # [px]
    fps: float | None = Field(default=None, gt=0)  # [Hz]
    exposure_us: float | None = Field(default=None, gt=0)
    gain_db: float | None = None
    pace: Literal["recorded", "fast"] = "recorded"  # file replay
    timeout_s: float = Field(default=1.0, gt=0)  # frame timeout of the control loop


class SerialConfig(_Section):
    port: str = "auto"  # "auto" = discover the Mega by USB VID:PID on every (re)connect
    baudrate: int = 115200
    boot_wait_s: float = Field(default=2.0, ge=0)
    handshake_timeout_s: float = Field(default=3.0, gt=0)
    heartbeat_hz: float = Field(default=20.0, ge=10)
    reply_timeout_s: float = Field(default=0.25, gt=0)
    backoff_max_s: float = Field(default=5.0, gt=0)


class CoilPairConfig(_Section):
    name: str
    turns: int = Field(gt=0)
    radius_mm: float = Field(gt=0)
    separation_mm: float = Field(gt=0)
    mounting: str = ""

    def pair(self) -> CoilPair:
        return CoilPair(
            self.name, self.turns, self.radius_mm / 1e3, self.separation_mm / 1e3, self.mounting
        )


def _paper_pair(name: str) -> CoilPairConfig:
    p = PAPER_PAIRS[name]
    return CoilPairConfig(
        name=name,
        turns=p.turns,
        radius_mm=p.radius * 1e3,
        separation_mm=p.separation * 1e3,
        mounting=p.mounting,
    )


class CalibrationConfig(_Section):
    """Firmware channels 0, 1, 2 in order; ``axes`` = the signed image axis each drives."""

    channels: tuple[CoilPairConfig, CoilPairConfig, CoilPairConfig] = (
        _paper_pair("medium"),
        _paper_pair("large"),
        _paper_pair("small"),
    )
    axes: tuple[str, str, str] = ("+x", "+y", "+z")
    mT_per_A: Vec3 | None = None  # measured with a gaussmeter; overrides Biot–Savart

    @field_validator("axes")
    @classmethod
    def _valid_axes(cls, axes: tuple[str, str, str]) -> tuple[str, str, str]:
        if sorted(parse_axis(a)[0] for a in axes) != [0, 1, 2]:
            raise ValueError(f"axes must use x, y and z once each, got {axes}")
        return axes


class LimitsConfig(_Section):
    max_current_A: Vec3 = (1.0, 1.0, 1.0)
    max_field_mT: float = Field(default=10.0, gt=0)
    max_frequency_Hz: float = Field(default=100.0, gt=0)


class ObjectiveConfig(_Section):
    """One objective of the microscope: its name, magnification and image scale [µm/px]."""

    name: str = Field(min_length=1, max_length=40)
    magnification: float = Field(gt=0)
    um_per_px: float = Field(gt=0, le=10_000)


#: The paper's camera (BFS-U3-50S5C, 3.45 µm pixels) behind the common objectives, with no
#: adapter magnification: µm/px = 3.45 / M.
PAPER_OBJECTIVES = tuple(
    ObjectiveConfig(name=f"{m:g}x", magnification=m, um_per_px=round(3.45 / m, 6))
    for m in (4.0, 10.0, 20.0, 40.0)
)


class OpticsConfig(_Section):
    """The objective in use and its scale, and the objectives the dashboard offers as scale
    presets (``[[optics.objectives]]``)."""

    objective: str = "4x"
    um_per_px: float = Field(default=0.8625, gt=0)  # 3.45 µm pixels (BFS-U3-50S5C) / 4× objective
    objectives: tuple[ObjectiveConfig, ...] = Field(default=PAPER_OBJECTIVES, max_length=32)

    @field_validator("objectives")
    @classmethod
    def _unique_names(cls, objectives: tuple[ObjectiveConfig, ...]) -> tuple[ObjectiveConfig, ...]:
        names = [o.name for o in objectives]
        if len(set(names)) != len(names):
            raise ValueError(f"objective names must be unique, got {names}")
        return objectives


class SegmentationConfig(_Section):
    """The rig's own segmentation, where it differs from the software's defaults (a value
    left out keeps the default): the dashboard's Segmentation panel starts from it, and an
    operator's saved tuning is dropped once this changes.  Checked by the backend
    (``backend.vision.tuning.SegmentationSettings``): polarity ``dark`` | ``bright`` | ``hsv``,
    method ``fixed`` | ``otsu`` | ``triangle`` | ``adaptive``, threshold [gray level 0-255],
    min_area [px²], grid g [px], flat_field [px] (divide the illumination out first, keeping
    features up to that size; 0 = off)."""

    polarity: Literal["dark", "bright", "hsv"] | None = None
    method: Literal["fixed", "otsu", "triangle", "adaptive"] | None = None
    threshold: int | None = Field(default=None, ge=0, le=255)
    min_area: float | None = Field(default=None, ge=0)
    grid: int | None = Field(default=None, ge=2, le=512)
    flat_field: float | None = Field(default=None, ge=0, allow_inf_nan=False)


class PumpConfig(_Section):
    """A syringe pump feeding the chip's channel (paper Fig. 8A).  ``kind = "ne1000"`` is a
    New Era NE-1000 family pump on ``port`` (RS-232 basic mode at ``baudrate``, pump
    ``address`` 0-99) with a syringe of ``syringe_diameter_mm`` inside diameter; ``"sim"``
    is the simulated pump (the sim rig's channel scenes have one without this section).  The
    channel's cross-section (``channel_width_um`` × ``channel_depth_um``) turns a rate into
    the mean flow speed ū = Q / A; ``max_rate_ul_min`` bounds what an operator may set."""

    kind: Literal["ne1000", "sim"] = "ne1000"
    port: str = ""  # "/dev/ttyUSB0", "COM5": the USB-RS-232 adapter (no discovery)
    baudrate: int = Field(default=19200, gt=0)
    address: int = Field(default=0, ge=0, le=99)
    syringe_diameter_mm: float = Field(default=4.78, ge=0.1, le=80.0)  # BD 1 mL
    reply_timeout_s: float = Field(default=0.5, gt=0, le=10.0)
    max_rate_ul_min: float = Field(default=100.0, gt=0, le=1e5)
    channel_width_um: float = Field(default=1000.0, gt=0)
    channel_depth_um: float = Field(default=200.0, gt=0)

    @property
    def channel_area_um2(self) -> float:
        return self.channel_width_um * self.channel_depth_um


class RigConfig(BaseSettings):
    model_config = SettingsConfigDict(
        env_prefix="PARKOUR_RIG_", env_nested_delimiter="__", extra="forbid", frozen=True
    )

    camera: CameraConfig = CameraConfig()
    serial: SerialConfig = SerialConfig()
    calibration: CalibrationConfig = CalibrationConfig()
    limits: LimitsConfig = LimitsConfig()
    optics: OpticsConfig = OpticsConfig()
    segmentation: SegmentationConfig = SegmentationConfig()
    pump: PumpConfig | None = None

    @classmethod
    def settings_customise_sources(
        cls,
        settings_cls: type[BaseSettings],
        init_settings: PydanticBaseSettingsSource,
        env_settings: PydanticBaseSettingsSource,
        dotenv_settings: PydanticBaseSettingsSource,
        file_secret_settings: PydanticBaseSettingsSource,
    ) -> tuple[PydanticBaseSettingsSource, ...]:
        return init_settings, env_settings, TomlConfigSettingsSource(settings_cls)

    def helmholtz(self) -> HelmholtzRig:
        c, lim = self.calibration, self.limits
        pairs = (c.channels[0].pair(), c.channels[1].pair(), c.channels[2].pair())
        limits = CoilLimits(lim.max_current_A, lim.max_field_mT, lim.max_frequency_Hz)
        return HelmholtzRig(pairs, c.axes, c.mT_per_A, limits)

    def link_timing(self) -> LinkTiming:
        from hardware.coils.arduino import LinkTiming

        s = self.serial
        return LinkTiming(
            baudrate=s.baudrate,
            boot_wait=s.boot_wait_s,
            handshake_timeout=s.handshake_timeout_s,
            heartbeat_hz=s.heartbeat_hz,
            reply_timeout=s.reply_timeout_s,
            backoff_max=s.backoff_max_s,
        )

    def open_coils(self) -> ArduinoCoils:
        from hardware.coils.arduino import ArduinoCoils

        return ArduinoCoils(self.serial.port, self.helmholtz(), self.link_timing())

    def open_pump(self) -> Pump | None:
        """The ``[pump]``'s NE-1000 (after its handshake), or None without one; a ``"sim"``
        pump needs a simulated world and is built by the sim rig instead (ValueError here)."""
        p = self.pump
        if p is None:
            return None
        if p.kind == "sim":
            raise ValueError('[pump] kind = "sim" needs the simulated rig (--rig sim)')
        if not p.port:
            raise ValueError("[pump] port is required for an NE-1000 (e.g. /dev/ttyUSB0)")
        from hardware.pumps import NE1000Pump, PumpTiming

        timing = PumpTiming(baudrate=p.baudrate, reply_timeout=p.reply_timeout_s)
        return NE1000Pump(p.port, p.syringe_diameter_mm, p.address, timing)

    def open_camera(self) -> Camera:
        from hardware import cameras

        c = self.camera
        if c.kind == "file":
            return cameras.FileCamera(c.source, pace=c.pace)
        if c.kind == "spinnaker":
            return cameras.SpinnakerCamera(c.source or None, exposure_us=c.exposure_us,
                                           gain_db=c.gain_db)  # fmt: skip
        source: int | str = int(c.source) if c.source.isdigit() else c.source
        return cameras.OpenCVCamera(source, c.width, c.height, c.fps)


def load_rig_config(path: str | Path | None = None) -> RigConfig:
    """Load ``path`` (else ``$PARKOUR_RIG_CONFIG``, else built-in defaults); env overrides."""
    path = path or os.environ.get(ENV_FILE_VAR)
    if not path:
        return RigConfig()
    file = Path(path)
    if not file.is_file():
        raise FileNotFoundError(f"rig config {file} not found")

    class _FromFile(RigConfig):
        model_config = SettingsConfigDict(toml_file=file)

    return RigConfig.model_validate(_FromFile().model_dump())
