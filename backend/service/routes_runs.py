"""Run routes: start, stop, pause/resume, history, note and tags, telemetry CSV, one filed
frame's telemetry (the replay's overlays), events, video segments (mp4v downloads) and the
frame archive (the stream's JPEGs, replayable in any browser).

Downloads carry names that say what they are (``Content-Disposition``): the run's id padded to
six digits and its start time [UTC, to the minute], e.g.
``run-000012_2026-12-17T16-03Z_telemetry.csv`` and ``run-000012.mp4``
(``run-000012_part-02.mp4`` when the run has several segments)."""

from __future__ import annotations

import threading
from collections import OrderedDict
from datetime import UTC, datetime
from pathlib import Path
from typing import Annotated, Any

from fastapi import APIRouter, HTTPException, Query, Response
from fastapi.responses import FileResponse, StreamingResponse

from backend.messages import Event, EventKind, Severity
from backend.recording.frame_archive import FrameArchiveReader, FrameNotFound
from backend.service.core import Service
from backend.service.deps import (
    AUTHED_STATUSES,
    CONTROL_STATUSES,
    AuthedDep,
    ControlDep,
    ServiceDep,
)
from backend.service.errors import (
    ACTION_STATUSES,
    BODY_STATUSES,
    GUARD_STATUSES,
    WRITE_STATUSES,
    documented,
    http_errors,
)
from backend.service.responses import (
    EmptyFramesManifest,
    FramesManifest,
    RunAnnotated,
    RunDeleted,
    RunOut,
    RunPinned,
    RunRecord,
    RunStarted,
    RunStateOut,
    RunStopped,
    UnfinishedSegment,
    VideoManifest,
    VideoSegment,
)
from backend.service.retention import RunActive, delete_run
from backend.service.schemas import PathId, PinIn, QueryOffset, RunAnnotateIn, RunIn
from backend.telemetry import TelemetryMessage

router = APIRouter(prefix="/api/runs", tags=["runs"], responses=documented(*GUARD_STATUSES))
MEDIA = {".mp4": "video/mp4", ".webm": "video/webm"}
CD = "Content-Disposition"
#: A runner action on the current run: the token and lease, and the loop's answer.
ACTION = documented(*CONTROL_STATUSES, *ACTION_STATUSES)
#: A read of one run by id: no such run, or an id out of range.
READ = documented(404, 422)


def _file(description: str, *media_types: str) -> dict[int | str, dict[str, Any]]:
    """``responses=`` for a file answer (no JSON body): its media types, and the read errors."""
    binary = {"schema": {"type": "string", "format": "binary"}}
    return {
        200: {"description": description, "content": dict.fromkeys(media_types, binary)},
        **READ,
    }


def _run_or_404(service: Service, run_id: int) -> dict[str, Any]:
    run = service.store.get_run(run_id)
    if run is None:
        raise HTTPException(404, f"no run {run_id}")
    return run


def run_stem(run_id: int, started_at: float) -> str:
    """``run-000012_2026-12-17T16-03Z``: the id and the start [UTC, minutes; no colons, so
    the name is valid on every file system]."""
    start = datetime.fromtimestamp(started_at, UTC).strftime("%Y-%m-%dT%H-%MZ")
    return f"run-{run_id:06d}_{start}"


def segment_filename(run_id: int, idx: int, n_segments: int, suffix: str) -> str:
    """``run-000012.mp4`` for a run's only segment, ``run-000012_part-02.mp4`` for the second
    of several (``idx`` counts from 0)."""
    part = "" if n_segments <= 1 else f"_part-{idx + 1:02d}"
    return f"run-{run_id:06d}{part}{suffix}"


def _attachment(filename: str) -> str:
    return f'attachment; filename="{filename}"'


@router.post("", status_code=201, responses={**ACTION, **documented(*BODY_STATUSES)})
async def start_run(body: RunIn, service: ServiceDep, client: ControlDep) -> RunStarted:
    """Start recording a run (409: E-stop latched, a run active, no robot or no target)."""
    service.log_control(client, "run_start", note=body.note, run_kind=str(body.kind))
    with http_errors():
        run_id = await service.wait(service.runner.start_run(client, body.note, body.kind))
    return RunStarted(run_id=run_id)


@router.post("/current/stop", responses=ACTION)
async def stop_run(service: ServiceDep, client: ControlDep) -> RunStopped:
    run_id = service.runner.status.run_id
    if run_id is None:
        raise HTTPException(409, "no run is active")
    service.log_control(client, "run_stop", run=run_id)
    with http_errors():
        await service.wait(service.runner.stop_run(f"operator stop by {client}"))
    return RunStopped(run_id=run_id, stopped=True)


@router.post("/current/pause", responses=ACTION)
async def pause_run(service: ServiceDep, client: ControlDep) -> RunStateOut:
    service.log_control(client, "run_pause")
    with http_errors():
        await service.wait(service.runner.pause())
    return RunStateOut(state=service.runner.status.state)


@router.post("/current/resume", responses=ACTION)
async def resume_run(service: ServiceDep, client: ControlDep) -> RunStateOut:
    service.log_control(client, "run_resume")
    with http_errors():
        await service.wait(service.runner.resume())
    return RunStateOut(state=service.runner.status.state)


@router.get("", responses=documented(422))
def list_runs(
    service: ServiceDep,
    limit: Annotated[int, Query(ge=1, le=1000)] = 100,
    offset: QueryOffset = 0,
) -> list[RunRecord]:
    """The runs, newest first."""
    return [RunRecord.model_validate(run) for run in service.store.list_runs(limit, offset)]


@router.get("/{run_id}", responses=READ)
def get_run(run_id: PathId, service: ServiceDep) -> RunOut:
    run = _run_or_404(service, run_id)
    return RunOut.model_validate({**run, "n_telemetry": service.store.count_telemetry(run_id)})


@router.get(
    "/{run_id}/telemetry.csv",
    response_class=StreamingResponse,
    responses=_file("One row per frame; nested fields as dotted columns (robot.x).", "text/csv"),
)
def telemetry_csv(run_id: PathId, service: ServiceDep) -> StreamingResponse:
    """The run's telemetry, streamed in chunks by an export process over a read-only
    connection (:mod:`backend.recording.export`): memory stays bounded whatever the run's
    length, and the loop, the writer and the server's interpreter never wait on it."""
    run = _run_or_404(service, run_id)
    name = f"{run_stem(run_id, run['started_at'])}_telemetry.csv"
    headers = {"Content-Disposition": _attachment(name), "Access-Control-Expose-Headers": CD}
    chunks = service.store.stream_telemetry_csv(run_id)
    return StreamingResponse(chunks, media_type="text/csv", headers=headers)


@router.patch(
    "/{run_id}", responses=documented(*BODY_STATUSES, *AUTHED_STATUSES, *WRITE_STATUSES, 404)
)
def annotate_run(
    run_id: PathId, body: RunAnnotateIn, service: ServiceDep, client: AuthedDep
) -> RunAnnotated:
    """Edit a run's note and tags, during the run or after it (the token, when one is
    configured, but not the control lease: a note moves nothing).  Tags are kept unique, in
    the order given."""
    run = _run_or_404(service, run_id)
    given = body.model_fields_set
    note = ((body.note or "").strip() or None) if "note" in given else run["note"]
    tags = list(dict.fromkeys(body.tags or [])) if "tags" in given else list(run["tags"])
    service.store.annotate_run(run_id, note, tags)
    service.log_control(client, "annotate_run", run=run_id, note=note, tags=list(tags))
    return RunAnnotated(run_id=run_id, note=note, tags=tags)


@router.get("/{run_id}/telemetry/{seq}", responses=READ)
def telemetry_at(run_id: PathId, seq: PathId, service: ServiceDep) -> TelemetryMessage:
    """The filed frame at ``seq``, else the newest before it: what the replay draws over the
    frame (robot, target, steer point, obstacles [px]; 404 before the run's first row)."""
    _run_or_404(service, run_id)
    row = service.store.telemetry_at(run_id, seq)
    if row is None:
        raise HTTPException(404, f"run {run_id} has no telemetry at or before frame {seq}")
    return row


@router.get("/{run_id}/events", responses=READ)
def run_events(
    run_id: PathId, service: ServiceDep, limit: Annotated[int, Query(ge=1, le=100_000)] = 10_000
) -> list[Event]:
    _run_or_404(service, run_id)
    return service.store.events(run_id, limit)


@router.delete("/{run_id}", responses=documented(*CONTROL_STATUSES, 404, 409))
def remove_run(run_id: PathId, service: ServiceDep, client: ControlDep) -> RunDeleted:
    """Delete a finished run: its record, events, telemetry, frame archive and videos (409:
    the run is active)."""
    _run_or_404(service, run_id)
    try:
        freed = delete_run(service.settings, service.store, run_id, service.runner.status.run_id)
    except RunActive as exc:
        raise HTTPException(409, str(exc)) from exc
    message = f"{client} deleted run {run_id} ({freed / 1e6:.1f} MB)"
    service.runner.event(EventKind.RUN_DELETED, Severity.WARNING, message, client, run=run_id)
    return RunDeleted(run_id=run_id, deleted=True, freed_bytes=freed)


@router.put("/{run_id}/pin", responses=documented(*BODY_STATUSES, *CONTROL_STATUSES, 404))
def pin_run(run_id: PathId, body: PinIn, service: ServiceDep, client: ControlDep) -> RunPinned:
    """Pin a run (retention never deletes it) or unpin it."""
    _run_or_404(service, run_id)
    service.store.set_pinned(run_id, body.pinned)
    service.log_control(client, "pin_run", run=run_id, pinned=body.pinned)
    return RunPinned(run_id=run_id, pinned=body.pinned)


@router.get("/{run_id}/video", responses=READ)
def video_manifest(run_id: PathId, service: ServiceDep) -> VideoManifest:
    """Finalised (playable) segments with their frame-sequence ranges, each file at ``url``;
    ``unfinished`` lists the segments still being written or left ``unreadable`` by a crash."""
    _run_or_404(service, run_id)
    segments = [
        (s, {k: v for k, v in s.items() if k != "path"})
        for s in service.store.video_segments(run_id)
    ]
    n = len(segments)
    return VideoManifest(
        run_id=run_id,
        segments=[
            VideoSegment.model_validate(
                {
                    **shown,
                    "url": _segment_url(run_id, s),
                    "plays_in_browser": s["codec"] in BROWSER_CODECS
                    or (s["codec"] is None and s["path"].endswith(".webm")),
                    "filename": segment_filename(run_id, s["idx"], n, Path(s["path"]).suffix),
                }
            )
            for s, shown in segments
            if s["status"] == "finalised"
        ],
        unfinished=[
            UnfinishedSegment.model_validate(shown)
            for s, shown in segments
            if s["status"] != "finalised"
        ],
    )


#: The codecs a browser's <video> plays (mp4v only downloads).
BROWSER_CODECS = ("h264", "vp80")


def _segment_url(run_id: int, segment: dict[str, Any]) -> str:
    return f"/api/runs/{run_id}/video/{segment['idx']}{Path(segment['path']).suffix}"


@router.get(
    "/{run_id}/video/{name}",
    response_class=FileResponse,
    responses=_file("A finalised segment (``<idx>.<suffix>``).", *MEDIA.values()),
)
def video_segment(run_id: PathId, name: str, service: ServiceDep) -> FileResponse:
    stem, _, suffix = name.partition(".")
    if not stem.isdecimal():
        raise HTTPException(422, f"a video segment is <index>.<suffix>, not {name!r}")
    idx = int(stem)
    segments = service.store.video_segments(run_id)
    for seg in segments:
        path = Path(seg["path"])
        playable = seg["status"] == "finalised" and path.is_file()
        if seg["idx"] == idx and path.suffix == f".{suffix}" and playable:
            name = segment_filename(run_id, idx, len(segments), path.suffix)
            return FileResponse(
                path,
                media_type=MEDIA.get(path.suffix, "video/mp4"),
                filename=name,
                headers={"Access-Control-Expose-Headers": CD},
            )
    raise HTTPException(404, f"no video segment {name} for run {run_id}")


_READERS: OrderedDict[Path, FrameArchiveReader] = OrderedDict()
_READERS_LOCK = threading.Lock()
MAX_READERS = 8


def _archive(service: Service, run_id: int) -> FrameArchiveReader:
    """The run's archive reader (cached, refreshed so a live run's new frames show)."""
    _run_or_404(service, run_id)
    directory = service.settings.frames_dir(run_id).resolve()
    with _READERS_LOCK:
        reader = _READERS.get(directory)
        if reader is None:
            if not FrameArchiveReader.exists(directory):
                raise HTTPException(404, f"run {run_id} has no frame archive")
            try:
                reader = FrameArchiveReader(directory)
            except ValueError as exc:
                raise HTTPException(404, f"run {run_id}: {exc}") from exc
            _READERS[directory] = reader
            while len(_READERS) > MAX_READERS:
                _READERS.popitem(last=False)
        _READERS.move_to_end(directory)
    reader.refresh()
    return reader


@router.get("/{run_id}/frames", responses=READ)
def frames_manifest(run_id: PathId, service: ServiceDep) -> FramesManifest | EmptyFramesManifest:
    """Archived stream frames: count, seq range, capture times [epoch s], fps, size [px]."""
    manifest = _archive(service, run_id).manifest()
    body = {"run_id": run_id, **manifest, "url": f"/api/runs/{run_id}/frames/{{seq}}.jpg"}
    if manifest["count"] == 0:
        return EmptyFramesManifest.model_validate(body)
    return FramesManifest.model_validate(body)


@router.get(
    "/{run_id}/frames/{seq}.jpg",
    response_class=Response,
    responses=_file(
        "The JPEG; its own seq in X-Frame-Seq, its capture time [epoch s] in X-Frame-T-Capture.",
        "image/jpeg",
    ),
)
def frame_jpeg(run_id: PathId, seq: PathId, service: ServiceDep) -> Response:
    """The newest archived frame at or before ``seq`` (its own seq in ``X-Frame-Seq``)."""
    try:
        frame = _archive(service, run_id).at_or_before(seq)
    except FrameNotFound as exc:
        raise HTTPException(404, f"run {run_id}: {exc}") from exc
    headers = {
        "Content-Disposition": f'inline; filename="run-{run_id:06d}_frame-{frame.seq:06d}.jpg"',
        "X-Frame-Seq": str(frame.seq),
        "X-Frame-T-Capture": repr(frame.t_capture),
        "Cache-Control": "private, max-age=86400",
        "Access-Control-Expose-Headers": "X-Frame-Seq, X-Frame-T-Capture",
    }
    return Response(frame.jpeg, media_type="image/jpeg", headers=headers)
