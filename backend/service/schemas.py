"""Request bodies with bounds: out-of-range values get a 422 naming the field and the bound.

No float field takes NaN or ±Infinity (``1e309`` parses as Infinity), every integer is bounded
(ids and indices fit SQLite's signed 64 bits), and no string holds a lone surrogate (it could
be neither stored nor sent back as UTF-8).
"""

from __future__ import annotations

from typing import Annotated

from fastapi import Path, Query
from pydantic import AfterValidator, BaseModel, ConfigDict, Field

from backend.loop.contract import Controller
from backend.loop.status import MAX_AMPLITUDE_MT, MAX_FREQUENCY_HZ, RunKind
from backend.vision.config import Polarity, ThresholdMethod
from backend.vision.tuning import MAX_FLAT_FIELD, MAX_MIN_AREA
from hardware.protocols import CameraSettings

INT64_MAX = 2**63 - 1
#: The most points one ``PUT`` replaces a list with.
MAX_POINTS = 256
COORD = Field(ge=0.0, le=100_000.0, description="image coordinate [px]")
#: Path and query integers (ids, offsets, indices): ``0 ≤ n < 2**63``.
PathId = Annotated[int, Path(ge=0, le=INT64_MAX)]
QueryOffset = Annotated[int, Query(ge=0, le=INT64_MAX)]


def no_surrogates(text: str) -> str:
    try:
        text.encode("utf-8")
    except UnicodeEncodeError as exc:
        raise ValueError("text must be valid Unicode (no lone surrogates)") from exc
    return text


Text = Annotated[str, AfterValidator(no_surrogates)]


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class PointIn(Strict):
    x: float = COORD
    y: float = COORD


class PointAdd(PointIn):
    index: int | None = Field(
        default=None, ge=0, le=INT64_MAX, description="insert position (default: append)"
    )


class PointsIn(Strict):
    points: list[tuple[float, float]] = Field(max_length=MAX_POINTS)


class OrderIn(Strict):
    order: list[Annotated[int, Field(ge=0, le=INT64_MAX)]] = Field(
        max_length=MAX_POINTS, description="a permutation of the current indices"
    )


class InflationIn(Strict):
    delta: float = Field(ge=0.0, le=1000.0, description="extra safety margin δ(i) [px]")


class LeaseIn(Strict):
    takeover: bool = False
    renew: bool = Field(
        default=False,
        description="a heartbeat: renew the lease only if you hold it, never take a free one; "
        "the answer's holder says whether you still do",
    )
    reason: Text | None = Field(
        default=None,
        max_length=200,
        description="why you take control: logged, and shown to the operator you displace",
    )


class PinIn(Strict):
    pinned: bool


class RunIn(Strict):
    note: Text | None = Field(default=None, max_length=500)
    kind: RunKind = Field(
        default=RunKind.AUTO,
        description="auto: the navigator drives; manual: the operator drives (POST /api/manual)",
    )


class ManualIn(Strict):
    """One manual-drive command, valid for the deadman's TTL (refresh it while driving)."""

    heading: float = Field(description="rolling direction θ [rad], from +x toward +y (image)")
    speed: float = Field(ge=0.0, le=1.0, description="fraction of f (0: coils to zero now)")
    assist: bool = Field(
        default=True,
        description="the navigator's collision veto turns (or holds) a heading that would hit"
        " an obstacle within its horizon; it then drives from the next frame, not at once",
    )
    seq: int | None = Field(
        default=None,
        ge=0,
        le=INT64_MAX,
        description="increasing per client: a command older than one already seen is ignored",
    )


class ParamsIn(Strict):
    """Partial update of :class:`backend.loop.contract.LoopParams` plus runner thresholds."""

    alpha: float | None = Field(default=None, ge=1.0, le=50.0, description="AGP strip factor α")
    robot_radius: float | None = Field(default=None, gt=0.0, le=500.0, description="R [px]")
    arrival_radius: float | None = Field(default=None, gt=0.0, le=1000.0, description="γ [px]")
    frequency: float | None = Field(default=None, gt=0.0, le=MAX_FREQUENCY_HZ, description="f [Hz]")
    amplitude: float | None = Field(
        default=None, gt=0.0, le=MAX_AMPLITUDE_MT, description="B0 [mT]"
    )
    controller: Controller | None = None
    use_global: bool | None = None
    loop_targets: bool | None = None
    lost_robot_frames: int | None = Field(
        None, ge=1, le=10_000, description="zero the coils and fail the run after N lost frames"
    )


#: One run tag: 1–32 letters, digits or ``_.:+-`` (no spaces or commas: a tag list is typed
#: as ``a, b``).
Tag = Annotated[str, Field(min_length=1, max_length=32, pattern=r"^[\w.:+-]+$")]


class RunAnnotateIn(Strict):
    """A run's note and tags (``PATCH /api/runs/{id}``); a field left out keeps its value,
    a null or blank note clears it."""

    note: Text | None = Field(default=None, max_length=500)
    tags: list[Tag] | None = Field(default=None, max_length=20, description="at most 20")


class CameraIn(Strict):
    """Camera settings to change (``PUT /api/camera``); those left out stay as they are."""

    exposure_ms: float | None = Field(default=None, gt=0.0, le=10_000.0, description="[ms]")
    gain_db: float | None = Field(default=None, ge=-100.0, le=100.0, description="[dB]")
    fps: float | None = Field(default=None, gt=0.0, le=10_000.0, description="[Hz]")
    auto_exposure: bool | None = None

    def settings(self) -> CameraSettings:
        return CameraSettings(**self.model_dump())


class SegmentationIn(Strict):
    """Segmentation settings to change (``PUT /api/segmentation``); those left out stay as they
    are (the bounds are :class:`backend.vision.tuning.SegmentationSettings`')."""

    polarity: Polarity | None = Field(
        default=None, description="dark or bright objects, or hsv (inside the HSV box)"
    )
    method: ThresholdMethod | None = Field(
        default=None, description="fixed (uses threshold), otsu, triangle or adaptive"
    )
    threshold: int | None = Field(
        default=None, ge=0, le=255, description="the fixed method's level [gray level, 0-255]"
    )
    min_area: float | None = Field(
        default=None, ge=0.0, le=MAX_MIN_AREA, description="smaller blobs are ignored [px²]"
    )
    grid: int | None = Field(
        default=None, ge=2, le=512, description="cell side g of walls and large contours [px]"
    )
    flat_field: float | None = Field(
        default=None,
        ge=0.0,
        le=MAX_FLAT_FIELD,
        description="divide the illumination out first, keeping features up to this size "
        "[px]; 0 = off",
    )

    def change(self) -> dict[str, object]:
        return self.model_dump(exclude_none=True)
