"""Deleting runs and keeping the recordings within ``PARKOUR_RETENTION`` (max GB, max age,
keep pinned): a run's database rows and its files (frame archive, video segments) go
together, never those of the active run.  Pruning runs when the service starts and after each
run ends, on a thread of its own, so no request and no loop cycle waits for the disk.
"""

from __future__ import annotations

import logging
import shutil
import threading
import time
from collections.abc import Callable
from pathlib import Path

from pydantic import JsonValue

from backend.messages import EventKind, Severity
from backend.recording.retention import RetentionPolicy, RunUsage, runs_to_prune, tree_bytes
from backend.recording.store import Store
from backend.settings import Settings

log = logging.getLogger(__name__)


class RunActive(Exception):
    """The run is being recorded; stop it first (HTTP 409)."""


def run_paths(settings: Settings, store: Store, run_id: int) -> list[Path]:
    """The files a run left: its frame archive and its video segments."""
    videos = [Path(seg["path"]) for seg in store.video_segments(run_id)]
    return [settings.frames_dir(run_id), settings.video_dir / f"run_{run_id:06d}", *videos]


def delete_run(settings: Settings, store: Store, run_id: int, active: int | None) -> int:
    """Delete a finished run's rows and files; returns the bytes freed."""
    if run_id == active:
        raise RunActive(f"run {run_id} is being recorded; stop it first")
    paths = run_paths(settings, store, run_id)
    freed = tree_bytes(paths)
    store.delete_run(run_id)
    for path in paths:
        if path.is_dir():
            shutil.rmtree(path, ignore_errors=True)
        else:
            path.unlink(missing_ok=True)
    return freed


class Pruner:
    """Applies the retention policy on request, one pass at a time, on its own thread."""

    def __init__(self, settings: Settings, store: Store, active: Callable[[], int | None]) -> None:
        self.settings, self.store, self._active = settings, store, active
        self.policy = RetentionPolicy.parse(settings.retention, settings.recording_min_free_gb)
        self._lock = threading.Lock()

    def request(self) -> None:
        """Start a pruning pass in the background (skipped while one runs)."""
        if self.policy.max_gb == 0 and self.policy.max_age_days == 0:
            return
        threading.Thread(target=self.prune, name="retention", daemon=True).start()

    def prune(self) -> list[int]:
        """One pass: delete what the policy says, oldest first; returns the runs deleted."""
        if not self._lock.acquire(blocking=False):
            return []
        try:
            return self._prune()
        finally:
            self._lock.release()

    def _prune(self) -> list[int]:
        active = self._active()
        usage = [
            RunUsage(
                run["id"],
                run["started_at"],
                bool(run.get("pinned")),
                tree_bytes(run_paths(self.settings, self.store, run["id"])),
            )  # fmt: skip
            for run in self.store.list_runs(limit=1_000_000)
            if run["id"] != active and run["status"] != "running"
        ]
        doomed = runs_to_prune(usage, self.policy, time.time())
        freed = 0
        for run_id in doomed:
            try:
                freed += delete_run(self.settings, self.store, run_id, self._active())
            except (RunActive, OSError) as exc:
                log.warning("retention kept run %s: %s", run_id, exc)
        if doomed:
            self.store.add_event(
                None, EventKind.RETENTION, Severity.INFO,
                f"retention deleted {len(doomed)} run(s), {freed / 1e9:.2f} GB",
                data={"runs": list[JsonValue](doomed), "freed_bytes": freed},
            )  # fmt: skip
        return doomed
