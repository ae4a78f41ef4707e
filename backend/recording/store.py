"""Embedded run store: SQLite in WAL mode (runs, events, per-frame telemetry, video segments).

Run records follow the bluesky run-stop schema: every run ends with ``status`` ``success``,
``abort`` or ``fail`` and a ``reason``.  Telemetry rows are buffered and committed in batches
(every ``batch_rows`` rows or ``flush_s`` seconds); events commit at once.  Times are Unix
epoch [s]; a telemetry row is keyed by the camera frame ``seq``, which also indexes video.
A run that a crash left ``running`` becomes ``fail: interrupted`` when the store opens, and
keeps its data.
All methods are thread-safe (one connection behind a lock).
"""

from __future__ import annotations

import csv
import io
import json
import sqlite3
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from backend.messages import Event, EventKind, ExitStatus, Severity

SCHEMA = """
CREATE TABLE IF NOT EXISTS runs (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    started_at REAL NOT NULL, ended_at REAL,
    status TEXT NOT NULL, reason TEXT,
    params TEXT NOT NULL, rig TEXT NOT NULL, software_version TEXT NOT NULL,
    targets TEXT NOT NULL, waypoints TEXT NOT NULL, operator TEXT,
    n_frames INTEGER NOT NULL DEFAULT 0
);
CREATE TABLE IF NOT EXISTS events (
    id INTEGER PRIMARY KEY AUTOINCREMENT, run_id INTEGER, t REAL NOT NULL,
    kind TEXT NOT NULL, severity TEXT NOT NULL, message TEXT NOT NULL,
    client TEXT, data TEXT
);
CREATE TABLE IF NOT EXISTS telemetry (
    run_id INTEGER NOT NULL, seq INTEGER NOT NULL, t_capture REAL NOT NULL, data TEXT NOT NULL
);
CREATE INDEX IF NOT EXISTS telemetry_run ON telemetry(run_id, seq);
CREATE INDEX IF NOT EXISTS events_run ON events(run_id, id);
CREATE TABLE IF NOT EXISTS video_segments (
    run_id INTEGER NOT NULL, idx INTEGER NOT NULL, path TEXT NOT NULL,
    first_seq INTEGER NOT NULL, last_seq INTEGER NOT NULL, n_frames INTEGER NOT NULL,
    fps REAL NOT NULL, width INTEGER NOT NULL, height INTEGER NOT NULL,
    PRIMARY KEY (run_id, idx)
);
"""

EXIT_STATUSES = tuple(ExitStatus)


@dataclass(frozen=True, slots=True)
class RunStart:
    """What a run records when it starts."""

    params: dict[str, Any]
    rig: dict[str, Any]
    software_version: str
    targets: list[tuple[float, float]]
    waypoints: list[tuple[float, float]]
    operator: str | None = None


class Store:
    """The SQLite store; open with :meth:`open`, close with :meth:`close`."""

    def __init__(self, path: Path, batch_rows: int = 50, flush_s: float = 1.0) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self._db = sqlite3.connect(path, check_same_thread=False, isolation_level=None)
        self._db.row_factory = sqlite3.Row
        self._lock = threading.RLock()
        self._pending: list[tuple[int, int, float, str]] = []
        self._last_flush = time.monotonic()
        self._batch_rows = batch_rows
        self._flush_s = flush_s
        self._db.execute("PRAGMA journal_mode=WAL")
        self._db.execute("PRAGMA synchronous=NORMAL")
        self._db.executescript(SCHEMA)
        self.recovered = self._recover_interrupted()

    # -- runs -----------------------------------------------------------------------------

    def _recover_interrupted(self) -> list[int]:
        """Mark runs a crash left ``running`` as ``fail: interrupted`` (data kept)."""
        with self._lock:
            ids = [r["id"] for r in self._db.execute("SELECT id FROM runs WHERE status='running'")]
            for run_id in ids:
                self._db.execute(
                    "UPDATE runs SET status='fail', reason='interrupted', ended_at=?, "
                    "n_frames=(SELECT COUNT(*) FROM telemetry WHERE run_id=?) WHERE id=?",
                    (time.time(), run_id, run_id),
                )
                self._insert_event(
                    run_id, EventKind.RUN_INTERRUPTED, Severity.ERROR, "run left by a crash"
                )
            return ids

    def create_run(self, start: RunStart) -> int:
        with self._lock:
            cur = self._db.execute(
                "INSERT INTO runs (started_at, status, params, rig, software_version, targets, "
                "waypoints, operator) VALUES (?, 'running', ?, ?, ?, ?, ?, ?)",
                (
                    time.time(),
                    json.dumps(start.params),
                    json.dumps(start.rig),
                    start.software_version,
                    json.dumps(start.targets),
                    json.dumps(start.waypoints),
                    start.operator,
                ),
            )
            assert cur.lastrowid is not None
            return cur.lastrowid

    def end_run(self, run_id: int, status: ExitStatus, reason: str) -> None:
        if status not in EXIT_STATUSES:
            raise ValueError(f"exit status must be one of {EXIT_STATUSES}, not {status!r}")
        with self._lock:
            self.flush()
            self._db.execute(
                "UPDATE runs SET status=?, reason=?, ended_at=?, "
                "n_frames=(SELECT COUNT(*) FROM telemetry WHERE run_id=?) WHERE id=?",
                (status, reason, time.time(), run_id, run_id),
            )

    def get_run(self, run_id: int) -> dict[str, Any] | None:
        with self._lock:
            row = self._db.execute("SELECT * FROM runs WHERE id=?", (run_id,)).fetchone()
        return _run_dict(row) if row else None

    def list_runs(self, limit: int = 100, offset: int = 0) -> list[dict[str, Any]]:
        with self._lock:
            rows = self._db.execute(
                "SELECT * FROM runs ORDER BY id DESC LIMIT ? OFFSET ?", (limit, offset)
            ).fetchall()
        return [_run_dict(r) for r in rows]

    # -- events ---------------------------------------------------------------------------

    def add_event(
        self,
        run_id: int | None,
        kind: EventKind,
        severity: Severity,
        message: str,
        client: str | None = None,
        data: dict[str, Any] | None = None,
    ) -> Event:
        """Record one event (committed at once) and return it."""
        with self._lock:
            return self._insert_event(run_id, kind, severity, message, client, data)

    def _insert_event(
        self,
        run_id: int | None,
        kind: EventKind,
        severity: Severity,
        message: str,
        client: str | None = None,
        data: dict[str, Any] | None = None,
    ) -> Event:
        t = time.time()
        blob = json.dumps(data) if data is not None else None
        cur = self._db.execute(
            "INSERT INTO events (run_id, t, kind, severity, message, client, data) "
            "VALUES (?, ?, ?, ?, ?, ?, ?)",
            (run_id, t, kind, severity, message, client, blob),
        )
        assert cur.lastrowid is not None
        return Event(cur.lastrowid, run_id, t, kind, severity, message, client, data)

    def events(self, run_id: int | None = None, limit: int = 1000) -> list[Event]:
        query = "SELECT * FROM events" + (" WHERE run_id=?" if run_id is not None else "")
        args: tuple[Any, ...] = (run_id,) if run_id is not None else ()
        with self._lock:
            rows = self._db.execute(query + " ORDER BY id LIMIT ?", (*args, limit)).fetchall()
        return [_event(r) for r in rows]

    def recent_events(self, limit: int = 200, after_id: int = 0) -> list[Event]:
        """The newest ``limit`` events with id > ``after_id``, oldest first (all runs)."""
        with self._lock:
            rows = self._db.execute(
                "SELECT * FROM events WHERE id > ? ORDER BY id DESC LIMIT ?", (after_id, limit)
            ).fetchall()
        return [_event(r) for r in rows][::-1]

    # -- telemetry ------------------------------------------------------------------------

    def add_telemetry(self, run_id: int, seq: int, t_capture: float, data: dict[str, Any]) -> None:
        """Buffer one row; commits when the batch is full or ``flush_s`` has passed."""
        with self._lock:
            self._pending.append((run_id, seq, t_capture, json.dumps(data)))
            due = time.monotonic() - self._last_flush >= self._flush_s
            if len(self._pending) >= self._batch_rows or due:
                self.flush()

    def flush(self) -> None:
        """Commit buffered telemetry rows in one transaction."""
        with self._lock:
            self._last_flush = time.monotonic()
            if not self._pending:
                return
            rows, self._pending = self._pending, []
            self._db.execute("BEGIN")
            self._db.executemany("INSERT INTO telemetry VALUES (?, ?, ?, ?)", rows)
            self._db.execute("COMMIT")

    def telemetry(self, run_id: int) -> list[dict[str, Any]]:
        return list(self.iter_telemetry(run_id))

    def iter_telemetry(self, run_id: int) -> Iterator[dict[str, Any]]:
        with self._lock:
            rows = self._db.execute(
                "SELECT seq, t_capture, data FROM telemetry WHERE run_id=? ORDER BY rowid",
                (run_id,),
            ).fetchall()
        for r in rows:
            yield {"seq": r["seq"], "t_capture": r["t_capture"], **json.loads(r["data"])}

    def count_telemetry(self, run_id: int) -> int:
        with self._lock:
            row = self._db.execute("SELECT COUNT(*) FROM telemetry WHERE run_id=?", (run_id,))
            return int(row.fetchone()[0])

    def telemetry_csv(self, run_id: int) -> str:
        """Telemetry as CSV; nested values are flattened to dotted columns (``robot.x``)."""
        flat = [_flatten(row) for row in self.iter_telemetry(run_id)]
        columns: dict[str, None] = {"seq": None, "t_capture": None}
        for row in flat:
            columns.update(dict.fromkeys(row))
        out = io.StringIO()
        writer = csv.DictWriter(out, fieldnames=list(columns), extrasaction="ignore")
        writer.writeheader()
        writer.writerows(flat)
        return out.getvalue()

    # -- video ----------------------------------------------------------------------------

    def add_video_segment(self, run_id: int, idx: int, path: str, meta: dict[str, Any]) -> None:
        """Record (or update) one video segment's file and its frame-sequence range."""
        with self._lock:
            self._db.execute(
                "INSERT OR REPLACE INTO video_segments VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (
                    run_id,
                    idx,
                    path,
                    meta["first_seq"],
                    meta["last_seq"],
                    meta["n_frames"],
                    meta["fps"],
                    meta["width"],
                    meta["height"],
                ),
            )

    def video_segments(self, run_id: int) -> list[dict[str, Any]]:
        with self._lock:
            rows = self._db.execute(
                "SELECT * FROM video_segments WHERE run_id=? ORDER BY idx", (run_id,)
            ).fetchall()
        return [dict(r) for r in rows]

    def close(self) -> None:
        with self._lock:
            self.flush()
            self._db.close()


def _run_dict(row: sqlite3.Row) -> dict[str, Any]:
    run = dict(row)
    for key in ("params", "rig", "targets", "waypoints"):
        run[key] = json.loads(run[key])
    return run


def _flatten(value: Any, prefix: str = "") -> dict[str, Any]:
    """``{"robot": {"x": 1}}`` → ``{"robot.x": 1}``; lists become ``key.0``, ``key.1`` …"""
    if isinstance(value, dict):
        items: Any = value.items()
    elif isinstance(value, list | tuple):
        items = enumerate(value)
    else:
        return {prefix: value}
    out: dict[str, Any] = {}
    for key, item in items:
        out.update(_flatten(item, f"{prefix}.{key}" if prefix else str(key)))
    return out


def _event(row: sqlite3.Row) -> Event:
    data = json.loads(row["data"]) if row["data"] else None
    kind, severity = EventKind(row["kind"]), Severity(row["severity"])
    return Event(
        row["id"], row["run_id"], row["t"], kind, severity, row["message"], row["client"], data
    )
