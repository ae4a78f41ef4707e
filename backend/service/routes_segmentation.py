"""Segmentation tuning, live (issue #17 item 4).

``GET /api/segmentation`` gives the settings now, the rig's own, and the last frame's
threshold level and object count.  ``PUT`` changes some (the others stay; out of bounds or
non-finite is a 422 naming the field and its bound) between two frames of the loop, so no
frame is segmented half with one setting and half with another.  ``POST /auto`` picks them
from the newest frame (:func:`backend.vision.auto.auto_segment`) and applies them.  Both need
the control lease and are control events; the settings survive a restart on the same rig
(:mod:`backend.service.segmentation`) and every run records them in its parameters.

``GET /mask`` is the viewer's: the newest frame's foreground mask as a PNG at the stream's
size, drawn for that request only (the loop copies its mask only while someone asks).
"""

from __future__ import annotations

import asyncio
from typing import Annotated, Literal

from fastapi import APIRouter, HTTPException, Query, Response
from pydantic import BaseModel, ConfigDict, Field

from backend.loop.contract import TunableSegmentation
from backend.service.core import Service
from backend.service.deps import CONTROL_STATUSES, ControlDep, ServiceDep
from backend.service.errors import BODY_STATUSES, GUARD_STATUSES, documented, http_errors
from backend.service.schemas import INT64_MAX, SegmentationIn
from backend.service.segmentation import MaskView, render_mask
from backend.vision.auto import Candidate, NoSegmentation, auto_segment
from backend.vision.config import Polarity, ThresholdMethod
from backend.vision.tuning import MaskFrame, MaskTap, SegmentationSettings

router = APIRouter(
    prefix="/api/segmentation", tags=["segmentation"], responses=documented(*GUARD_STATUSES)
)
#: How long a request waits for a frame (or its mask) before it answers 503 [s].
FRAME_WAIT_S = 2.0
MASK_POLL_S = 0.01  # how often a mask request looks for a newer mask [s]
#: What the auto sets (the rest of the settings stay as they are when it applies them).
AUTO_PICKS = {"polarity", "method", "threshold", "min_area"}


class SegmentationOut(BaseModel):
    model_config = ConfigDict(extra="forbid")

    settings: SegmentationSettings = Field(description="what the loop segments with now")
    rig: SegmentationSettings = Field(description="the rig's own (its config, else defaults)")
    level: int | None = Field(
        description="the last frame's global threshold [gray level] (None: adaptive, hsv)"
    )
    objects: int | None = Field(description="obstacles in the last frame (None before any)")
    seq: int = Field(description="the last processed frame (-1: none yet)")


class CandidateOut(BaseModel):
    """One (polarity, method) the auto tried, and how it scored."""

    model_config = ConfigDict(extra="forbid")

    polarity: Polarity
    method: ThresholdMethod
    level: int = Field(description="[gray level]")
    foreground: float = Field(description="fraction of the frame")
    min_area: float = Field(description="[px²]")
    objects: int
    counts: tuple[int, int, int] = Field(description="objects at level − 8, level, level + 8")
    stability: float = Field(description="smallest over largest of the three counts")
    contrast: float = Field(description="separability η of the two classes at the level")
    refused: str | None = Field(description="why it cannot be chosen (None: it can)")


class AutoOut(BaseModel):
    model_config = ConfigDict(extra="forbid")

    seq: int = Field(description="the frame it looked at")
    chosen: CandidateOut
    candidates: list[CandidateOut]
    segmentation: SegmentationOut = Field(description="the settings after it")


def _tunable(service: Service) -> TunableSegmentation:
    tunable = service.runner.tunable
    if tunable is None:
        raise HTTPException(409, "this pipeline has no segmentation to tune (PARKOUR_PIPELINE)")
    return tunable


def segmentation_out(service: Service) -> SegmentationOut:
    tunable = _tunable(service)
    obstacles = service.hub.obstacles()
    settings = tunable.segmentation()
    return SegmentationOut(
        settings=settings,
        rig=service.segmentation_own or settings,
        level=tunable.threshold_level(),
        objects=None if obstacles is None else len(obstacles),
        seq=service.runner.status.seq,
    )


@router.get("", responses=documented(409))
def get_segmentation(service: ServiceDep) -> SegmentationOut:
    return segmentation_out(service)


@router.put("", responses=documented(*BODY_STATUSES, *CONTROL_STATUSES, 409, 503))
async def set_segmentation(
    body: SegmentationIn, service: ServiceDep, client: ControlDep
) -> SegmentationOut:
    """Change some settings, from the next frame on (the others stay as they are)."""
    _tunable(service)
    change = body.change()
    with http_errors():
        await service.wait(service.runner.set_segmentation(change))
    service.log_control(client, "segmentation", **{k: str(v) for k, v in change.items()})
    return segmentation_out(service)


@router.post("/auto", responses=documented(*CONTROL_STATUSES, 409, 422, 503))
async def auto(service: ServiceDep, client: ControlDep) -> AutoOut:
    """Pick polarity, method, threshold and smallest area from the newest frame (both
    polarities with Otsu and triangle; the objects must be the minority of the frame and the
    most stable count wins: :mod:`backend.vision.auto`) and apply them.  422: no candidate
    finds objects (a blank frame); 503: no frame has arrived."""
    tunable = _tunable(service)
    frame = service.hub.frames.latest
    if frame is None:
        frame = await asyncio.to_thread(service.hub.frames.after, -1, FRAME_WAIT_S)
    if frame is None:
        raise HTTPException(503, f"no camera frame within {FRAME_WAIT_S:g} s")
    try:
        result = await asyncio.to_thread(auto_segment, frame.image, tunable.segmentation())
    except NoSegmentation as exc:
        raise HTTPException(422, str(exc)) from exc
    chosen = result.settings
    picked = chosen.model_dump(include=AUTO_PICKS)  # a grid g set meanwhile stays
    with http_errors():
        await service.wait(service.runner.set_segmentation(picked))
    service.log_control(
        client, "segmentation_auto", seq=frame.seq, polarity=str(chosen.polarity),
        method=str(chosen.method), threshold=chosen.threshold, min_area=chosen.min_area,
        objects=result.chosen.objects,
    )  # fmt: skip
    return AutoOut(
        seq=frame.seq,
        chosen=_candidate_out(result.chosen),
        candidates=[_candidate_out(c) for c in result.candidates],
        segmentation=segmentation_out(service),
    )


def _candidate_out(c: Candidate) -> CandidateOut:
    return CandidateOut(
        polarity=c.polarity, method=c.method, level=c.level, foreground=c.foreground,
        min_area=c.min_area, objects=c.objects, counts=c.counts, stability=c.stability,
        contrast=c.contrast, refused=c.refused,
    )  # fmt: skip


async def _next_mask(tap: MaskTap, since: int) -> MaskFrame | None:
    """The first mask newer than ``since``, waited for on the event loop (no thread is held
    while the loop catches up), or None after :data:`FRAME_WAIT_S`."""
    loop = asyncio.get_running_loop()
    deadline = loop.time() + FRAME_WAIT_S
    while True:
        tap.ask()
        shown = tap.latest
        if shown is not None and shown.seq > since:
            return shown
        if loop.time() >= deadline:
            return None
        await asyncio.sleep(MASK_POLL_S)


MASK_HEADERS = {
    "X-Frame-Seq": {"description": "the frame the mask is of", "schema": {"type": "integer"}},
    "X-Threshold-Level": {
        "description": "its global level [gray level], or none",
        "schema": {"type": "string"},
    },
    "X-Objects": {"description": "objects found in it", "schema": {"type": "integer"}},
}


@router.get(
    "/mask",
    response_class=Response,
    responses={
        200: {
            "content": {"image/png": {"schema": {"type": "string", "format": "binary"}}},
            "description": "the mask",
            "headers": MASK_HEADERS,
        },
        **documented(409, 422, 503),
    },
)
async def mask(
    service: ServiceDep,
    view: Annotated[Literal["mask", "overlay"], Query(description="mask or overlay")] = "mask",
    after: Annotated[int, Query(ge=-1, le=INT64_MAX, description="a frame seq seen")] = -1,
) -> Response:
    """The newest frame's foreground mask (robot included), newer than ``after`` and than the
    frame before the last processed one, at the stream's size: ``mask`` white objects on
    black (a one-bit PNG), ``overlay`` a translucent tint over the objects only (RGBA, about
    ten times the encoding work; the dashboard tints the mask itself)."""
    tap = _tunable(service).mask_tap()
    since = max(after, service.runner.status.seq - 1)
    shown = await _next_mask(tap, since)
    if shown is None:
        raise HTTPException(503, f"no new frame within {FRAME_WAIT_S:g} s")
    size = service.server_info().stream
    png = await asyncio.to_thread(render_mask, shown, size.width, size.height, MaskView(view))
    headers = {
        "X-Frame-Seq": str(shown.seq),
        "X-Threshold-Level": "none" if shown.level is None else str(shown.level),
        "X-Objects": str(shown.objects),
        "Cache-Control": "no-store",
    }
    return Response(png, media_type="image/png", headers=headers)
