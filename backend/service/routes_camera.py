"""Camera settings (issue #17): exposure [ms], gain [dB], frame rate [Hz] and the camera's own
auto-exposure, as far as the camera has them, plus a one-shot auto-exposure.

``PUT /api/camera/scale`` sets the image scale [µm/px], measured with the dashboard's tool or
from one of the rig's objectives (``[[optics.objectives]]``), named in every later run's
parameters.
``GET /api/camera`` says which settings the camera has (with their ranges), their values and
the newest frame's brightness; ``PUT`` changes some (a setting the camera lacks, or a value out
of its range, is a 422 and changes nothing); ``POST /api/camera/auto`` adjusts the exposure
until the frame's mean gray level reaches its target
(:func:`backend.service.camera_control.auto_expose`).  Changes need the control lease, and
each is a control event.  Settings touch only the camera, never the coil path.
"""

from __future__ import annotations

import asyncio

from fastapi import APIRouter, HTTPException
from pydantic import BaseModel, ConfigDict, Field, model_validator

from backend.service.camera_control import NoFrames, auto_expose, frame_levels
from backend.service.core import Service
from backend.service.deps import CONTROL_STATUSES, ControlDep, ServiceDep
from backend.service.errors import BODY_STATUSES, GUARD_STATUSES, documented
from backend.service.schemas import CameraIn, Strict
from hardware.camera_settings import UNITS
from hardware.protocols import DeviceFault, UnsupportedSetting

router = APIRouter(prefix="/api/camera", tags=["camera"], responses=documented(*GUARD_STATUSES))


class SettingLimit(BaseModel):
    """A setting the camera has: its range and unit (on/off settings: 0..1)."""

    model_config = ConfigDict(extra="forbid")

    minimum: float
    maximum: float
    unit: str


class LevelsOut(BaseModel):
    """The newest frame's brightness: its seq, mean gray level (0–255) and clipped fraction."""

    model_config = ConfigDict(extra="forbid")

    seq: int
    mean: float
    saturated: float = Field(description="fraction of pixels at or above 250")


class SettingsOut(BaseModel):
    """Values of the settings the camera has (None: it has not that one)."""

    model_config = ConfigDict(extra="forbid")

    exposure_ms: float | None = Field(description="[ms]")
    gain_db: float | None = Field(description="[dB]")
    fps: float | None = Field(description="[Hz]")
    auto_exposure: bool | None = Field(description="the camera's own continuous auto-exposure")


class CameraOut(BaseModel):
    model_config = ConfigDict(extra="forbid")

    camera: str = Field(description="the rig's camera class")
    limits: dict[str, SettingLimit] = Field(description="the settings it has, by name")
    settings: SettingsOut
    levels: LevelsOut | None = Field(description="the newest frame's (None before any)")


class AutoOut(BaseModel):
    """The one-shot auto-exposure's result, and the camera after it."""

    model_config = ConfigDict(extra="forbid")

    exposure_ms: float = Field(description="the exposure it left [ms]")
    mean: float = Field(description="the mean gray level measured there")
    target: float
    steps: int
    converged: bool
    stopped_by: str = Field(description="target, limit or steps")
    camera: CameraOut


class ScaleIn(Strict):
    """The image scale: a value (measured with the dashboard's tool), or the name of one of the
    rig's objectives, whose µm/px it sets; exactly one of the two."""

    um_per_px: float | None = Field(default=None, gt=0.0, le=10_000.0, description="[µm/px]")
    objective: str | None = Field(
        default=None, min_length=1, max_length=40, description="an objective preset's name"
    )

    @model_validator(mode="after")
    def _one(self) -> ScaleIn:
        if (self.um_per_px is None) == (self.objective is None):
            raise ValueError("give either um_per_px or objective, not both or neither")
        return self


class ObjectiveOut(BaseModel):
    """One of the rig's objectives (``[[optics.objectives]]``)."""

    model_config = ConfigDict(extra="forbid")

    name: str
    magnification: float
    um_per_px: float = Field(description="[µm/px]")


class ScaleOut(BaseModel):
    model_config = ConfigDict(extra="forbid")

    um_per_px: float = Field(description="the scale now [µm/px]")
    rig_um_per_px: float = Field(description="the rig's own, from its config [µm/px]")
    objective: str | None = Field(description="the preset that set it (None: by hand)")
    objectives: list[ObjectiveOut] = Field(description="the rig's objectives, as presets")


def camera_out(service: Service) -> CameraOut:
    camera = service.rig.camera
    frame = service.hub.frames.latest
    levels = None if frame is None else frame_levels(frame)
    values = camera.settings()
    return CameraOut(
        camera=type(camera).__name__,
        limits={
            name: SettingLimit(minimum=r.minimum, maximum=r.maximum, unit=UNITS[name])
            for name, r in camera.limits().items()
        },
        settings=SettingsOut(
            exposure_ms=values.exposure_ms,
            gain_db=values.gain_db,
            fps=values.fps,
            auto_exposure=values.auto_exposure,
        ),
        levels=None if levels is None else LevelsOut(
            seq=levels.seq, mean=round(levels.mean, 2), saturated=round(levels.saturated, 5)
        ),
    )  # fmt: skip


@router.get("")
def get_camera(service: ServiceDep) -> CameraOut:
    return camera_out(service)


@router.put("", responses=documented(*BODY_STATUSES, *CONTROL_STATUSES, 503))
async def set_camera(body: CameraIn, service: ServiceDep, client: ControlDep) -> CameraOut:
    """Change some settings (422 for one the camera lacks or out of its range, and nothing
    changes; 503 when the camera does not answer)."""
    change = body.settings()
    try:
        await asyncio.to_thread(service.rig.camera.configure, change)
    except (UnsupportedSetting, ValueError) as exc:
        raise HTTPException(422, str(exc)) from exc
    except DeviceFault as exc:
        raise HTTPException(503, str(exc)) from exc
    service.log_control(client, "camera", **change.given())
    return camera_out(service)


@router.post("/auto", responses=documented(*CONTROL_STATUSES, 422, 503))
async def auto_exposure(service: ServiceDep, client: ControlDep) -> AutoOut:
    """One-shot auto-exposure: the exposure that brings the frame's mean gray level to its
    target (422: the camera has no exposure; 503: no frames arrive)."""
    try:
        result = await asyncio.to_thread(auto_expose, service.rig.camera, service.hub.frames)
    except UnsupportedSetting as exc:
        raise HTTPException(422, str(exc)) from exc
    except (NoFrames, DeviceFault) as exc:
        raise HTTPException(503, str(exc)) from exc
    service.log_control(
        client, "camera_auto", exposure_ms=result.exposure_ms, mean=round(result.mean, 2),
        stopped_by=result.stopped_by,
    )  # fmt: skip
    return AutoOut(
        exposure_ms=result.exposure_ms,
        mean=round(result.mean, 2),
        target=result.target,
        steps=result.steps,
        converged=result.converged,
        stopped_by=result.stopped_by,
        camera=camera_out(service),
    )


@router.get("/scale")
def get_scale(service: ServiceDep) -> ScaleOut:
    return ScaleOut(
        um_per_px=service.um_per_px,
        rig_um_per_px=service.rig.um_per_px,
        objective=service.runner.status.objective,
        objectives=[ObjectiveOut(**o.model_dump()) for o in service.rig.objectives],
    )


@router.put("/scale", responses=documented(*BODY_STATUSES, *CONTROL_STATUSES, 503))
async def set_scale(body: ScaleIn, service: ServiceDep, client: ControlDep) -> ScaleOut:
    """Set the image scale [µm/px], or choose an objective (422: the rig has none of that
    name): the HUD's scale bar, the telemetry's µm/s and every run started after it use it
    (with the objective's name in its parameters); it survives a restart while the rig's own
    stays the same.  Every page is told at once (a new ``serverInfo`` on ``/ws``)."""
    um_per_px = body.um_per_px
    if body.objective is not None:
        presets = {o.name: o.um_per_px for o in service.rig.objectives}
        if body.objective not in presets:
            names = ", ".join(presets) or "none"
            raise HTTPException(422, f"no objective {body.objective!r} on this rig ({names})")
        um_per_px = presets[body.objective]
    assert um_per_px is not None  # ScaleIn gives one of the two
    await service.wait(service.runner.set_scale(um_per_px, body.objective))
    service.broadcaster.publish_threadsafe(service.server_info())
    service.log_control(client, "scale", um_per_px=um_per_px, objective=body.objective)
    return get_scale(service)
