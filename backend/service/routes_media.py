"""Recording on demand (issue #17 item 5): clips of the live stream and snapshots of one frame
(:mod:`backend.service.media`), with their files.

``POST /api/clips`` starts a clip and ``POST /api/clips/stop`` ends it; ``GET /api/clips``
lists the finished segments (H.264, named by clip and start time) and says whether one is
recording.  ``POST /api/snapshots`` keeps the newest frame as a full-size PNG and its
telemetry as JSON.  Both need the token, not the lease: recording changes nothing on the rig.
"""

from __future__ import annotations

import asyncio

from fastapi import APIRouter, HTTPException
from fastapi.responses import FileResponse
from pydantic import BaseModel, ConfigDict, Field

from backend.service.core import Service
from backend.service.deps import AUTHED_STATUSES, AuthedDep, ServiceDep
from backend.service.errors import GUARD_STATUSES, WRITE_STATUSES, documented
from backend.service.media import SNAPSHOT, MediaUnavailable, snapshot
from backend.telemetry import TelemetryMessage

router = APIRouter(prefix="/api", tags=["media"], responses=documented(*GUARD_STATUSES))
BINARY = {"type": "string", "format": "binary"}


class ClipFileOut(BaseModel):
    model_config = ConfigDict(extra="forbid")

    name: str = Field(description="e.g. clip-0003_2026-12-17T10-04-05Z_segment-00.mp4")
    clip: int
    started: str = Field(description="UTC, ISO 8601 with '-' for ':'")
    segment: int
    bytes: int
    url: str


class ClipsOut(BaseModel):
    model_config = ConfigDict(extra="forbid")

    recording: int | None = Field(description="the clip being recorded, if any")
    started: str | None
    fault: str | None = Field(description="the recording's last write failure, if any")
    files: list[ClipFileOut] = Field(description="finished segments, newest clip first")


class SnapshotOut(BaseModel):
    model_config = ConfigDict(extra="forbid")

    stem: str = Field(description="the files' shared name, e.g. snap_2026-…Z_seq-000123")
    png_url: str
    json_url: str


def clips_out(service: Service) -> ClipsOut:
    clips = service.hub.clips
    current = clips.recording
    return ClipsOut(
        recording=None if current is None else current[0],
        started=None if current is None else current[1],
        fault=clips.fault,
        files=[
            ClipFileOut(
                name=f.name,
                clip=f.clip,
                started=f.started,
                segment=f.segment,
                bytes=f.bytes,
                url=f"/api/clips/{f.name}",
            )  # fmt: skip
            for f in clips.files()
        ],
    )


@router.get("/clips")
def list_clips(service: ServiceDep) -> ClipsOut:
    return clips_out(service)


@router.post("/clips", responses=documented(*AUTHED_STATUSES, *WRITE_STATUSES, 409))
def start_clip(service: ServiceDep, client: AuthedDep) -> ClipsOut:
    """Record the stream from the next frame on (409: a clip is already recording)."""
    try:
        number, _ = service.hub.start_clip()
    except MediaUnavailable as exc:
        raise HTTPException(409, str(exc)) from exc
    service.log_control(client, "clip_start", clip=number)
    return clips_out(service)


@router.post("/clips/stop", responses=documented(*AUTHED_STATUSES, *WRITE_STATUSES))
def stop_clip(service: ServiceDep, client: AuthedDep) -> ClipsOut:
    """End the clip (its last segment is finalised in the background; nothing to stop is
    not an error)."""
    stopped = service.hub.stop_clip()
    if stopped is not None:
        service.log_control(client, "clip_stop", clip=stopped[0])
    return clips_out(service)


@router.get(
    "/clips/{name}",
    response_class=FileResponse,
    responses={
        200: {
            "description": "A finished clip segment (H.264 MP4).",
            "content": {"video/mp4": {"schema": BINARY}},
        },
        **documented(404, 422),
    },
)
def clip_file(name: str, service: ServiceDep) -> FileResponse:
    path = service.hub.clips.path(name)
    if path is None:
        raise HTTPException(404, f"no finished clip segment {name!r}")
    return FileResponse(path, media_type="video/mp4", filename=name)


@router.post("/snapshots", responses=documented(*AUTHED_STATUSES, *WRITE_STATUSES, 503, 507))
async def take_snapshot(service: ServiceDep, client: AuthedDep) -> SnapshotOut:
    """Keep the newest frame (full size, PNG) and its telemetry (JSON) (503: no frame yet;
    507: the disk refused them, and neither is kept)."""
    hub = service.hub
    frame, message = hub.frames.latest, hub.latest
    try:
        stem = await asyncio.to_thread(snapshot, service.settings.snapshots_dir, frame, message)
    except MediaUnavailable as exc:
        raise HTTPException(503 if frame is None else 507, str(exc)) from exc
    service.log_control(client, "snapshot", stem=stem)
    base = f"/api/snapshots/{stem}"
    return SnapshotOut(stem=stem, png_url=f"{base}.png", json_url=f"{base}.json")


@router.get(
    "/snapshots/{name}",
    response_class=FileResponse,
    responses={
        200: {
            "description": "The snapshot's frame (``.png``) or its telemetry (``.json``).",
            "model": TelemetryMessage,
            "content": {"image/png": {"schema": BINARY}},
        },
        **documented(404, 422),
    },
)
def snapshot_file(name: str, service: ServiceDep) -> FileResponse:
    path = service.settings.snapshots_dir / name
    if SNAPSHOT.match(name) is None or not path.is_file():
        raise HTTPException(404, f"no snapshot file {name!r}")
    media = "image/png" if name.endswith(".png") else "application/json"
    return FileResponse(path, media_type=media, filename=name)
