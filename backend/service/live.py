"""The runner's observer in the service: frames to the encoder, messages to the WebSocket
broadcaster, a run's frames to its video recorder and its frame archive (the stream's JPEGs,
for browser replay).  Every method returns in microseconds: it touches no file (the sinks
open theirs on their own threads) and no database (the store only queues).  A sink that
fails reports it to the store, which marks the run's recording degraded; the run goes on.
While the store refuses recording (the disk below its free-space floor) a run's frames are
not recorded at all, and the run is marked degraded."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

from backend.loop.contract import AnnotatedImage
from backend.loop.status import RunnerStatus
from backend.messages import Event
from backend.recording.frame_archive import FrameArchiveWriter
from backend.recording.retention import GB, DiskGuard
from backend.recording.store import Store
from backend.recording.video import VideoRecorder
from backend.service.broadcast import Broadcaster, FrameEncoder, RunSinks
from backend.service.camera_control import FrameWatch
from backend.service.lease import LeaseState
from backend.service.media import Clips, MediaUnavailable
from backend.service.protocol import EventMessage, Lease, State
from backend.settings import Settings
from backend.telemetry import ObstacleTelemetry, TelemetryMessage
from hardware.protocols import Frame

# Status fields that change every frame; a state message goes out only when others change.
_PER_FRAME = ("seq", "fps", "robot", "frame_size")


class LiveHub:
    """Implements :class:`backend.loop.status.RunnerObserver` for the web service."""

    def __init__(self, broadcaster: Broadcaster, settings: Settings, store: Store) -> None:
        self.broadcaster = broadcaster
        self.settings = settings
        self.store = store
        self.encoder = FrameEncoder(
            broadcaster.publish_frame_threadsafe, settings.stream_max_width, settings.jpeg_quality
        )
        self.recorder: VideoRecorder | None = None
        self.archive: FrameArchiveWriter | None = None
        self._last_key: tuple[Any, ...] | None = None
        self._closers: list[threading.Thread] = []
        self._run_id: int | None = None
        self.on_run_end: Callable[[], None] | None = None  # e.g. a retention pass
        self.latest: TelemetryMessage | None = None  # the last frame's (one reference swap)
        self.frames = FrameWatch()  # the last frame itself, for the camera's settings
        #: told of every frame and its telemetry (each must only queue: the speed wizard)
        self.frame_listeners: list[Callable[[Frame, TelemetryMessage], None]] = []
        self.clips = Clips(settings.clips_dir, settings.video_fps,
                           settings.video_segment_frames)  # fmt: skip
        self._clip: VideoRecorder | None = None
        if settings.recording_min_free_gb > 0 and store.disk_guard is None:
            store.disk_guard = DiskGuard(settings.data_dir, settings.recording_min_free_gb * GB)

    def on_frame(self, image: AnnotatedImage, frame: Frame, message: TelemetryMessage) -> None:
        recording = self._run_id is not None and (self.recorder or self.archive)
        refusal = self.store.refuse_recording() if recording or self._clip else None
        if refusal is not None:  # the disk runs low: stop recording, not the run
            if recording and self._run_id is not None:
                self._stop_sinks()
                self.store.report_sink("frames", self._run_id, f"recording stopped: {refusal}")
            if self._clip is not None:
                self.stop_clip()  # the same floor as a run's recording
                self.clips.fault = f"clip stopped: {refusal}"
        self.latest = message
        self.frames.publish(frame)
        for listener in self.frame_listeners:
            listener(frame, message)
        self.encoder.submit(image, frame.seq, message.t_capture)
        self.broadcaster.publish_threadsafe(message)

    def obstacles(self) -> tuple[ObstacleTelemetry, ...] | None:
        """The last frame's obstacles (None before the first frame)."""
        latest = self.latest
        return None if latest is None else latest.obstacles

    def obstacle_centres(self) -> dict[int, tuple[float, float]]:
        """The last frame's obstacle centres [px] by track id."""
        return {o.id: o.center for o in self.obstacles() or ()}

    def on_event(self, event: Event) -> None:
        self.broadcaster.publish_threadsafe(event_message(event))

    def on_state(self, status: RunnerStatus) -> None:
        data = status.to_dict()
        key = tuple(str(v) for k, v in data.items() if k not in _PER_FRAME)
        if key == self._last_key:
            return
        self._last_key = key
        self.broadcaster.publish_threadsafe(state_message(status))

    def on_lease(self, lease: LeaseState) -> None:
        """Push a lease change to every browser (``op: lease``) so status bars update at once;
        after a takeover it names the displaced holder and the taker's reason."""
        message = lease_message(lease.holder, lease.since, lease.previous, lease.reason)
        self.broadcaster.publish_threadsafe(message)

    def on_run(self, run_id: int | None) -> None:
        self._stop_sinks()
        for name in ("frames", "video", "observer"):  # the last run's faults end with it
            self.store.report_sink(name, None, None)
        self._run_id = run_id
        if run_id is None:
            if self.on_run_end is not None:
                self.on_run_end()
            return
        if self.settings.record_frames:
            self.archive = FrameArchiveWriter(
                self.settings.frames_dir(run_id),
                queue_size=self.settings.frame_archive_queue,
                fsync_s=self.settings.frame_archive_fsync_s,
                max_fps=self.settings.frame_archive_max_fps,
                on_fault=lambda reason: self.store.report_sink("frames", run_id, reason),
            )
        if self.settings.record_video:
            self.recorder = VideoRecorder(
                self.settings.video_dir / f"run_{run_id:06d}",
                lambda idx, path, meta, state: self.store.add_video_segment(
                    run_id, idx, path, meta, state
                ),
                fps=self.settings.video_fps,
                segment_frames=self.settings.video_segment_frames,
                codec=self.settings.video_codec,
                on_fault=lambda reason: self.store.report_sink("video", run_id, reason),
            )
        self._attach()

    def start_clip(self) -> tuple[int, str]:
        """Record the stream on demand until :meth:`stop_clip` (clip number, start stamp);
        refused below the data disk's free-space floor, and stopped when the disk reaches it."""
        refusal = self.store.refuse_recording()
        if refusal is not None:
            raise MediaUnavailable(f"cannot record a clip: {refusal}")
        recorder, number, stamp = self.clips.start()
        self._clip = recorder
        self._attach()
        return number, stamp

    def stop_clip(self) -> tuple[int, str] | None:
        self._clip = None
        self._attach()
        return self.clips.stop()

    def _attach(self) -> None:
        """The sinks the encoder feeds from the next frame on (one reference swap)."""
        self.encoder.sinks = RunSinks(video=self.recorder, archive=self.archive, clip=self._clip)

    def _stop_sinks(self) -> None:
        """Detach the run's sinks and flush their queues off the worker thread."""
        old = [s for s in (self.recorder, self.archive) if s is not None]
        self.recorder, self.archive = None, None
        self._attach()
        for sink in old:
            closer = threading.Thread(target=sink.close, name="run-sink-close", daemon=True)
            closer.start()
            self._closers = [t for t in self._closers if t.is_alive()] + [closer]

    def close(self) -> None:
        self.on_run(None)
        self.stop_clip()
        self.encoder.close()
        for closer in self._closers:
            closer.join(timeout=30)


def lease_message(
    holder: str | None,
    since: float | None,
    previous: str | None = None,
    reason: str | None = None,
) -> Lease:
    """The lease's holder and since when it holds it, Unix epoch [s] (None when free); after
    a takeover, whom it displaced and why."""
    return Lease(
        op="lease", t=time.time(), holder=holder, since=since, previous=previous, reason=reason
    )


def state_message(status: RunnerStatus) -> State:
    """The runner's status snapshot as sent to clients (``op: state``)."""
    return State.model_validate({"op": "state", "t": time.time(), **status.to_dict()})


def event_message(event: Event) -> EventMessage:
    """A stored event as sent to clients (``op: event``)."""
    return EventMessage.model_validate({"op": "event", **event.to_json()})
