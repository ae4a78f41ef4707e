"""Storage bounds: the free-space floor and the retention policy (``PARKOUR_RETENTION``).

:class:`DiskGuard` measures the data disk's free space on a thread of its own every
``period_s`` seconds, so the control loop and the request handlers only read a cached number.
Below the floor, a new recording is refused (the run is not started, so the coils are never
driven for a run nobody can record), and a running run stops being recorded (the run goes on,
its recording is marked ``degraded``): see :mod:`backend.recording.writer` for the rule.
"""

from __future__ import annotations

import logging
import shutil
import threading
from dataclasses import dataclass
from pathlib import Path

log = logging.getLogger(__name__)
GB = 1e9


@dataclass(frozen=True, slots=True)
class RetentionPolicy:
    """``max_gb`` and ``max_age_days`` bound the recordings (0 = no bound); pinned runs are
    kept whatever their size or age when ``keep_pinned``; ``min_free_gb`` is the floor."""

    max_gb: float = 0.0
    max_age_days: float = 0.0
    keep_pinned: bool = True
    min_free_gb: float = 1.0

    @classmethod
    def parse(cls, text: str, min_free_gb: float = 1.0) -> RetentionPolicy:
        """``"max_gb=200,max_age_days=30,keep_pinned=true"`` (any subset; empty = no bound)."""
        fields: dict[str, float | bool] = {}
        for pair in filter(None, (p.strip() for p in text.split(","))):
            key, sep, value = pair.partition("=")
            key = key.strip()
            if not sep or key not in ("max_gb", "max_age_days", "keep_pinned"):
                raise ValueError(
                    "PARKOUR_RETENTION takes max_gb=N, max_age_days=N and keep_pinned=true|false"
                )
            if key == "keep_pinned":
                fields[key] = value.strip().lower() in ("1", "true", "yes")
            else:
                number = float(value)
                if not number >= 0 or number == float("inf"):
                    raise ValueError(f"PARKOUR_RETENTION {key} must be a finite number >= 0")
                fields[key] = number
        return cls(min_free_gb=min_free_gb, **fields)  # type: ignore[arg-type]


@dataclass(frozen=True, slots=True)
class RunUsage:
    """One finished run as retention sees it: id, start [epoch s], pinned, bytes on disk."""

    run_id: int
    started_at: float
    pinned: bool
    size_bytes: int


def runs_to_prune(runs: list[RunUsage], policy: RetentionPolicy, now: float) -> list[int]:
    """The runs to delete, oldest first: every unpinned run older than ``max_age_days``, then
    the oldest unpinned ones until the recordings fit in ``max_gb`` (0 = no bound)."""
    ordered = sorted(runs, key=lambda r: r.started_at)

    def protected(r: RunUsage) -> bool:
        return r.pinned and policy.keep_pinned

    doomed: set[int] = set()
    if policy.max_age_days > 0:
        cutoff = now - policy.max_age_days * 86_400
        doomed |= {r.run_id for r in ordered if r.started_at < cutoff and not protected(r)}
    if policy.max_gb > 0:
        total = sum(r.size_bytes for r in ordered if r.run_id not in doomed)
        for r in ordered:
            if total <= policy.max_gb * GB:
                break
            if r.run_id in doomed or protected(r):
                continue
            doomed.add(r.run_id)
            total -= r.size_bytes
    return [r.run_id for r in ordered if r.run_id in doomed]


def tree_bytes(paths: list[Path]) -> int:
    """Bytes of the files at or under ``paths`` (missing ones count 0)."""
    total = 0
    for path in paths:
        if path.is_file():
            total += path.stat().st_size
        elif path.is_dir():
            total += sum(f.stat().st_size for f in path.rglob("*") if f.is_file())
    return total


class DiskGuard:
    """The free space of ``path``'s disk, measured every ``period_s`` s on its own thread."""

    def __init__(self, path: Path, min_free_bytes: float, period_s: float = 2.0) -> None:
        self.path = path
        self.min_free_bytes = min_free_bytes
        self.free_bytes: float | None = None
        self._period_s = period_s
        self._stop = threading.Event()
        self.refresh()
        self._thread = threading.Thread(target=self._work, name="disk-guard", daemon=True)
        self._thread.start()

    @property
    def refusal(self) -> str | None:
        """Why a recording cannot start (or go on) now, or None."""
        free = self.free_bytes
        if free is None or free >= self.min_free_bytes:
            return None
        return (
            f"the data disk has {free / GB:.2f} GB free, "
            f"below the {self.min_free_bytes / GB:.2f} GB floor"
        )

    def refresh(self) -> None:
        try:
            self.free_bytes = float(shutil.disk_usage(self.path).free)
        except OSError as exc:
            log.warning("cannot measure the free space of %s: %s", self.path, exc)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(5)

    def _work(self) -> None:
        while not self._stop.wait(self._period_s):
            self.refresh()
