"""Request bodies with bounds: out-of-range values get a 422 naming the field and the bound."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field

from backend.loop.contract import Controller

COORD = Field(ge=0.0, le=100_000.0, description="image coordinate [px]")


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class PointIn(Strict):
    x: float = COORD
    y: float = COORD


class PointAdd(PointIn):
    index: int | None = Field(default=None, ge=0, description="insert position (default: append)")


class PointsIn(Strict):
    points: list[tuple[float, float]] = Field(max_length=256)


class OrderIn(Strict):
    order: list[int] = Field(max_length=256, description="a permutation of the current indices")


class InflationIn(Strict):
    delta: float = Field(ge=0.0, le=1000.0, description="extra safety margin δ(i) [px]")


class LeaseIn(Strict):
    takeover: bool = False


class RunIn(Strict):
    note: str | None = Field(default=None, max_length=500)


class ParamsIn(Strict):
    """Partial update of :class:`backend.loop.contract.LoopParams` plus runner thresholds."""

    alpha: float | None = Field(default=None, ge=1.0, le=50.0, description="AGP strip factor α")
    robot_radius: float | None = Field(default=None, gt=0.0, le=500.0, description="R [px]")
    arrival_radius: float | None = Field(default=None, gt=0.0, le=1000.0, description="γ [px]")
    frequency: float | None = Field(default=None, gt=0.0, le=100.0, description="f [Hz]")
    amplitude: float | None = Field(default=None, gt=0.0, le=20.0, description="B0 [mT]")
    controller: Controller | None = None
    use_global: bool | None = None
    loop_targets: bool | None = None
    lost_robot_frames: int | None = Field(
        None, ge=1, le=10_000, description="zero the coils and fail the run after N lost frames"
    )
