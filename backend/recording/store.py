"""Embedded run store: SQLite in WAL mode (runs, events, per-frame telemetry, video segments).

Run records follow the bluesky run-stop schema: every run ends with ``status`` ``success``,
``abort`` or ``fail`` and a ``reason``; ``recording`` says whether everything the run produced
was kept (``ok``) or some of it was dropped (``degraded``).  Times are Unix epoch [s]; a
telemetry row is keyed by the camera frame ``seq``, which also indexes video.

**Nothing here waits on the disk for its caller.**  Run and event ids are assigned in memory
(seeded from the database when the store opens), so :meth:`Store.create_run` and
:meth:`Store.add_event` return at once; every write is queued to the writer thread
(:mod:`backend.recording.writer`, which says what happens when writes fail).  Reads go through
read-only connections of their own; they first give the writer a moment to commit what was
queued before them (read-your-writes), and never wait longer while writes are failing.  The
runs this store started overlay their in-memory end state, so a stopped run never reads as
``running`` because its end is still queued behind a locked database.

A run's ``kind`` is ``auto`` (the navigator drove) or ``manual`` (the operator drove); runs
recorded before the column existed read as ``auto``.

A run of a protocol (:mod:`backend.experiments`) carries its protocol's id and its trial and
repeat index (:class:`ProtocolTag`; None for a run started by hand).  The protocols table files
each protocol's record as the JSON its package writes (the store never reads inside it).

A run that a crash left ``running`` becomes ``fail: interrupted`` when the store opens, with
``ended_at`` its last telemetry time (its start when it has none), and keeps its data; video
segments still open then are marked ``unreadable``.
"""

from __future__ import annotations

import json
import sqlite3
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from backend.messages import Event, EventData, EventKind, ExitStatus, Severity
from backend.recording.export import (
    flatten,
    iter_telemetry_csv,
    open_read_only,
    stream_telemetry_csv,
    telemetry_chunks,
)
from backend.recording.retention import DiskGuard
from backend.recording.writer import Write, Writer, WriterHealth, open_write_connection
from backend.telemetry import NOT_RECORDED, OVERLAY_FIELDS, TelemetryMessage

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
CREATE TABLE IF NOT EXISTS protocols (
    id INTEGER PRIMARY KEY, name TEXT NOT NULL, state TEXT NOT NULL,
    started_at REAL NOT NULL, record TEXT NOT NULL
);
"""
#: Columns added after the first schema (table, column, declaration).
MIGRATIONS = (
    ("runs", "recording", "TEXT NOT NULL DEFAULT 'ok'"),
    ("runs", "pinned", "INTEGER NOT NULL DEFAULT 0"),
    ("runs", "note", "TEXT"),
    ("runs", "kind", "TEXT NOT NULL DEFAULT 'auto'"),
    ("runs", "tags", "TEXT NOT NULL DEFAULT '[]'"),
    ("runs", "protocol_id", "INTEGER"),  # NULL: not a protocol's run
    ("runs", "protocol_trial", "INTEGER"),
    ("runs", "protocol_repeat", "INTEGER"),
    ("telemetry", "overlay", "TEXT"),  # the replay's per-frame lists (OVERLAY_FIELDS), or NULL
    ("video_segments", "status", "TEXT NOT NULL DEFAULT 'finalised'"),
    ("video_segments", "codec", "TEXT"),  # NULL: recorded before the codec was filed
)
EXIT_STATUSES = tuple(ExitStatus)
#: Run columns the record dicts (:meth:`Store.get_run`, :meth:`Store.list_runs`) leave out.
#: What deleting a run removes, children first (table, column naming the run).
DELETE_RUN = (
    ("telemetry", "run_id"),
    ("events", "run_id"),
    ("video_segments", "run_id"),
    ("runs", "id"),
)
#: Video segment states: being written, closed cleanly (playable), or cut off by a crash.
SEGMENT_STATES = ("recording", "finalised", "unreadable")
#: Longest a read waits for the writer to commit what was queued before it [s].
READ_SYNC_S = 2.0
END_RUN = (
    "UPDATE runs SET status=?, reason=?, ended_at=?, "
    "n_frames=(SELECT COUNT(*) FROM telemetry WHERE run_id=?) WHERE id=?"
)


@dataclass(frozen=True, slots=True)
class ProtocolTag:
    """The protocol a run belongs to: its id, and the trial and repeat index (from 0)."""

    protocol_id: int
    trial: int
    repeat: int


@dataclass(frozen=True, slots=True)
class RunStart:
    """What a run records when it starts."""

    params: dict[str, Any]
    rig: dict[str, Any]
    software_version: str
    targets: list[tuple[float, float]]
    waypoints: list[tuple[float, float]]
    operator: str | None = None
    note: str | None = None  # the operator's note at the start
    kind: str = "auto"  # who drives: "auto" (the navigator) or "manual" (the operator)
    protocol: ProtocolTag | None = None  # the protocol's trial this run is


class Store:
    """The SQLite store; open with the constructor, close with :meth:`close`."""

    def __init__(
        self, path: Path, batch_rows: int = 50, flush_s: float = 1.0, max_queue: int = 20_000
    ) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        db = open_write_connection(path)
        db.executescript(SCHEMA)
        _migrate(db)
        self.recovered = _recover_interrupted(db)
        self._next_run = _next_id(db, "runs")
        self._next_event = _next_id(db, "events")
        self._next_protocol = _next_id(db, "protocols")
        self._ids = threading.Lock()  # id counters only; never held across I/O
        self._ended: dict[int, tuple[str, str, float]] = {}  # run → (status, reason, ended_at)
        self._started: dict[int, dict[str, Any]] = {}
        self._queued: dict[int, int] = {}  # run → telemetry rows queued by this process
        self._local = threading.local()
        self._readers: list[sqlite3.Connection] = []
        self._sink_faults: dict[str, str] = {}
        self.disk_guard: DiskGuard | None = None  # the free-space floor, when one is set
        self._writer = Writer(db, batch_rows, flush_s, max_queue, max_queue)

    # -- health ----------------------------------------------------------------------------

    @property
    def health(self) -> WriterHealth:
        """The writer's health, with the run sinks' faults (frame archive, video) folded in."""
        h = self._writer.health
        if h.ok and self._sink_faults:
            return WriterHealth(
                False, next(iter(self._sink_faults.values())), h.dropped, h.failures
            )
        return h

    def report_sink(self, sink: str, run_id: int | None, reason: str | None) -> None:
        """A run sink (``frames``, ``video``) failed (``reason``) or works again (None)."""
        if reason is None:
            self._sink_faults.pop(sink, None)
            return
        self._sink_faults[sink] = f"{sink}: {reason}"
        if run_id is not None:
            self._writer.mark_degraded(run_id, f"{sink}: {reason}")

    def refuse_recording(self) -> str | None:
        """Why no recording may start or go on now (the disk below its floor), or None; a
        cached value, never a disk access."""
        guard = self.disk_guard
        return guard.refusal if guard is not None else None

    def recording_degraded(self, run_id: int) -> bool:
        return run_id in self._writer.degraded_runs

    def sync(self, timeout: float = READ_SYNC_S) -> bool:
        """Wait (≤ ``timeout`` s) until everything queued so far is committed."""
        return self._writer.sync(timeout)

    def flush(self) -> None:
        """Commit queued telemetry now (waits ≤ ``READ_SYNC_S``; never raises)."""
        self.sync()

    def _settle(self) -> None:
        """Read-your-writes: let the writer commit what was queued before this read."""
        if self._writer.health.ok and self._writer.pending:
            self._writer.sync(READ_SYNC_S)

    def _read(self) -> sqlite3.Connection:
        db: sqlite3.Connection | None = getattr(self._local, "db", None)
        if db is None:
            db = self._local.db = open_read_only(self.path)
            db.row_factory = sqlite3.Row
            self._readers.append(db)
        return db

    # -- runs -----------------------------------------------------------------------------

    def create_run(self, start: RunStart) -> int:
        """Assign the run's id and queue its record; returns at once."""
        with self._ids:
            run_id, self._next_run = self._next_run, self._next_run + 1
        tag = start.protocol
        tagged = (None, None, None) if tag is None else (tag.protocol_id, tag.trial, tag.repeat)
        row = {
            "id": run_id, "started_at": time.time(), "ended_at": None, "status": "running",
            "reason": None, "params": start.params, "rig": start.rig,
            "software_version": start.software_version, "targets": start.targets,
            "waypoints": start.waypoints, "operator": start.operator, "n_frames": 0,
            "recording": "ok", "pinned": 0, "note": start.note, "kind": start.kind, "tags": [],
            "protocol_id": tagged[0], "protocol_trial": tagged[1], "protocol_repeat": tagged[2],
        }  # fmt: skip
        self._started[run_id] = row
        self._writer.put_record(
            Write(
                "INSERT INTO runs (id, started_at, status, params, rig, software_version, "
                "targets, waypoints, operator, note, kind, protocol_id, protocol_trial, "
                "protocol_repeat) VALUES (?, ?, 'running', ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (
                    run_id,
                    row["started_at"],
                    json.dumps(start.params),
                    json.dumps(start.rig),
                    start.software_version,
                    json.dumps(start.targets),
                    json.dumps(start.waypoints),
                    start.operator,
                    start.note,
                    start.kind,
                    *tagged,
                ),  # fmt: skip
                run_id,
            )
        )
        return run_id

    def end_run(self, run_id: int, status: ExitStatus, reason: str) -> None:
        """Queue the run's end (with the rows queued before it); returns at once."""
        if status not in EXIT_STATUSES:
            raise ValueError(f"exit status must be one of {EXIT_STATUSES}, not {status!r}")
        ended_at = time.time()
        self._ended[run_id] = (str(status), reason, ended_at)
        self._writer.put_record(
            Write(END_RUN, (str(status), reason, ended_at, run_id, run_id), run_id),
            flush_rows=True,
        )

    def get_run(self, run_id: int) -> dict[str, Any] | None:
        self._settle()
        row = self._read().execute("SELECT * FROM runs WHERE id=?", (run_id,)).fetchone()
        return self._overlay(_run_dict(row) if row else None, run_id)

    def list_runs(self, limit: int = 100, offset: int = 0) -> list[dict[str, Any]]:
        self._settle()
        rows = (
            self._read()
            .execute("SELECT * FROM runs ORDER BY id DESC LIMIT ? OFFSET ?", (limit, offset))
            .fetchall()
        )
        return [r for r in (self._overlay(_run_dict(row), row["id"]) for row in rows) if r]

    def _overlay(self, run: dict[str, Any] | None, run_id: int) -> dict[str, Any] | None:
        """The database's record, with what this process knows and has not committed yet."""
        if run is None and run_id in self._started:
            run = dict(self._started[run_id])
        if run is None:
            return None
        degraded = self.recording_degraded(run_id)
        if run["status"] == "running" and run_id in self._started:
            # END_RUN counts the rows; until it commits, count them here: every row queued,
            # or, once rows have been dropped, only those really filed.
            run["n_frames"] = self._filed(run_id) if degraded else self._queued.get(run_id, 0)
        if run["status"] == "running" and run_id in self._ended:
            run["status"], run["reason"], run["ended_at"] = self._ended[run_id]
        if degraded:
            run["recording"] = "degraded"
        return run

    def _filed(self, run_id: int) -> int:
        row = self._read().execute("SELECT COUNT(*) FROM telemetry WHERE run_id=?", (run_id,))
        return int(row.fetchone()[0])

    def run_kind(self, run_id: int) -> str | None:
        """Who drove the run, ``auto`` or ``manual`` (None: no such run)."""
        if run_id in self._started:
            return str(self._started[run_id]["kind"])
        self._settle()
        row = self._read().execute("SELECT kind FROM runs WHERE id=?", (run_id,)).fetchone()
        return None if row is None else str(row[0])

    def set_pinned(self, run_id: int, pinned: bool) -> None:
        """Pin a run (retention never deletes a pinned run) or unpin it; returns at once."""
        if run_id in self._started:
            self._started[run_id]["pinned"] = int(pinned)
        self._writer.put_record(Write("UPDATE runs SET pinned=? WHERE id=?", (int(pinned), run_id)))

    def annotate_run(self, run_id: int, note: str | None, tags: list[str]) -> None:
        """Replace a run's note and tags (the operator's, editable at any time); returns at
        once."""
        if run_id in self._started:
            self._started[run_id].update(note=note, tags=list(tags))
        self._writer.put_record(
            Write("UPDATE runs SET note=?, tags=? WHERE id=?", (note, json.dumps(tags), run_id))
        )

    def delete_run(self, run_id: int) -> None:
        """Forget a finished run: its record, events, telemetry and segment rows (the caller
        deletes its files).  Waits for the writer, so a read after it no longer sees the run."""
        for table, column in DELETE_RUN:
            self._writer.put_record(Write(f"DELETE FROM {table} WHERE {column}=?", (run_id,)))
        self._started.pop(run_id, None)
        self._ended.pop(run_id, None)
        self.sync()

    def protocol_runs(self, protocol_id: int) -> list[dict[str, Any]]:
        """The runs of one protocol, oldest first."""
        self._settle()
        rows = (
            self._read()
            .execute("SELECT * FROM runs WHERE protocol_id=? ORDER BY id", (protocol_id,))
            .fetchall()
        )
        return [r for r in (self._overlay(_run_dict(row), row["id"]) for row in rows) if r]

    # -- protocols ------------------------------------------------------------------------

    def new_protocol_id(self) -> int:
        """Assign a protocol's id (in memory; returns at once)."""
        with self._ids:
            protocol_id, self._next_protocol = self._next_protocol, self._next_protocol + 1
        return protocol_id

    def save_protocol(
        self, protocol_id: int, name: str, state: str, started_at: float, record: str
    ) -> None:
        """File (or replace) a protocol's record, JSON text; returns at once."""
        self._writer.put_record(
            Write(
                "INSERT OR REPLACE INTO protocols (id, name, state, started_at, record) "
                "VALUES (?, ?, ?, ?, ?)",
                (protocol_id, name, state, started_at, record),
            )
        )

    def get_protocol(self, protocol_id: int) -> str | None:
        """A protocol's filed record (JSON text), or None."""
        self._settle()
        row = self._read().execute("SELECT record FROM protocols WHERE id=?", (protocol_id,))
        found = row.fetchone()
        return None if found is None else str(found[0])

    def list_protocols(self, limit: int = 100, offset: int = 0) -> list[str]:
        """The filed protocol records (JSON text), newest first."""
        self._settle()
        rows = self._read().execute(
            "SELECT record FROM protocols ORDER BY id DESC LIMIT ? OFFSET ?", (limit, offset)
        )
        return [str(r[0]) for r in rows.fetchall()]

    # -- events ---------------------------------------------------------------------------

    def add_event(
        self,
        run_id: int | None,
        kind: EventKind,
        severity: Severity,
        message: str,
        client: str | None = None,
        data: EventData | None = None,
    ) -> Event:
        """Queue one event and return it at once (its id is assigned here)."""
        with self._ids:
            event_id, self._next_event = self._next_event, self._next_event + 1
        ev = Event(event_id, run_id, time.time(), kind, severity, message, client, data)
        self._writer.put_record(Write(*_event_insert(ev), run_id))
        return ev

    def events(self, run_id: int | None = None, limit: int = 1000) -> list[Event]:
        self._settle()
        query = "SELECT * FROM events" + (" WHERE run_id=?" if run_id is not None else "")
        args: tuple[Any, ...] = (run_id,) if run_id is not None else ()
        rows = self._read().execute(query + " ORDER BY id LIMIT ?", (*args, limit)).fetchall()
        return [_event(r) for r in rows]

    def recent_events(self, limit: int = 200, after_id: int = 0) -> list[Event]:
        """The newest ``limit`` events with id > ``after_id``, oldest first (all runs)."""
        self._settle()
        rows = (
            self._read()
            .execute(
                "SELECT * FROM events WHERE id > ? ORDER BY id DESC LIMIT ?", (after_id, limit)
            )
            .fetchall()
        )
        return [_event(r) for r in rows][::-1]

    # -- telemetry ------------------------------------------------------------------------

    def add_telemetry(self, run_id: int, message: TelemetryMessage) -> None:
        """Queue one frame's row (:func:`filed_row`); the writer commits rows in batches
        (``batch_rows``, ``flush_s``)."""
        data, overlay = filed_row(message)
        row = (run_id, message.seq, message.t_capture, data, overlay)
        self._queued[run_id] = self._queued.get(run_id, 0) + 1
        self._writer.put_row(Write("", row, run_id))

    def telemetry(self, run_id: int) -> list[TelemetryMessage]:
        return list(self.iter_telemetry(run_id))

    def iter_telemetry(self, run_id: int) -> Iterator[TelemetryMessage]:
        """The run's filed frames by ``seq``, read in chunks (no statement stays open between
        them)."""
        self._settle()
        db = self._read()
        last = db.execute("SELECT MAX(rowid) FROM telemetry WHERE run_id=?", (run_id,))
        for rows in telemetry_chunks(db, run_id, last.fetchone()[0] or 0, overlay=True):
            for _, seq, t_capture, data, overlay in rows:
                yield _message(seq, t_capture, data, overlay)

    def telemetry_at(self, run_id: int, seq: int) -> TelemetryMessage | None:
        """The run's filed frame at ``seq``, else the newest before it (None: none so early)."""
        self._settle()
        row = (
            self._read()
            .execute(
                "SELECT seq, t_capture, data, overlay FROM telemetry WHERE run_id=? AND seq<=? "
                "ORDER BY seq DESC, rowid DESC LIMIT 1",
                (run_id, seq),
            )
            .fetchone()
        )
        return None if row is None else _message(*row)

    def count_telemetry(self, run_id: int) -> int:
        self._settle()
        return self._filed(run_id)

    def iter_telemetry_csv(self, run_id: int) -> Iterator[str]:
        """The run's CSV in chunks, from a read-only connection of its own (bounded memory)."""
        self._settle()
        return iter_telemetry_csv(self.path, run_id)

    def stream_telemetry_csv(self, run_id: int) -> Iterator[bytes]:
        """The run's CSV as bytes from an export child process (the server's GIL stays free)."""
        self._settle()
        return stream_telemetry_csv(self.path, run_id)

    def telemetry_csv(self, run_id: int) -> str:
        """Telemetry as CSV; nested values are flattened to dotted columns (``robot.x``)."""
        return "".join(self.iter_telemetry_csv(run_id))

    # -- video ----------------------------------------------------------------------------

    def add_video_segment(
        self, run_id: int, idx: int, path: str, meta: dict[str, Any], status: str = "finalised"
    ) -> None:
        """Record (or update) one video segment: its file, frame-sequence range and state."""
        if status not in SEGMENT_STATES:
            raise ValueError(f"segment status must be one of {SEGMENT_STATES}, not {status!r}")
        keys = ("first_seq", "last_seq", "n_frames", "fps", "width", "height")
        self._writer.put_record(
            Write(
                "INSERT OR REPLACE INTO video_segments (run_id, idx, path, first_seq, last_seq, "
                "n_frames, fps, width, height, status, codec) "
                "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (run_id, idx, path, *(meta[k] for k in keys), status, meta.get("codec")),
                run_id,
            )
        )

    def video_segments(self, run_id: int) -> list[dict[str, Any]]:
        self._settle()
        rows = (
            self._read()
            .execute("SELECT * FROM video_segments WHERE run_id=? ORDER BY idx", (run_id,))
            .fetchall()
        )
        return [dict(r) for r in rows]

    def close(self, timeout: float = 5.0) -> None:
        """Commit what is queued (≤ ``timeout`` s), then close every connection."""
        if self.disk_guard is not None:
            self.disk_guard.close()
        self._writer.close(timeout)
        for db in self._readers:
            db.close()
        self._readers.clear()


def filed_row(message: TelemetryMessage) -> tuple[str, str]:
    """A frame's filed JSON: the row (less :data:`~backend.telemetry.NOT_RECORDED` and the
    per-frame lists) and, apart, the lists (:data:`~backend.telemetry.OVERLAY_FIELDS`)."""
    data = message.model_dump_json(exclude=set(NOT_RECORDED | OVERLAY_FIELDS))
    return data, message.model_dump_json(include=set(OVERLAY_FIELDS))


def _message(seq: int, t_capture: float, data: str, overlay: str | None) -> TelemetryMessage:
    """A filed row back as the message (a row filed before the overlay column has none)."""
    row = {**json.loads(data), **(json.loads(overlay) if overlay else {})}
    return TelemetryMessage.model_validate({**row, "seq": seq, "t_capture": t_capture})


def _migrate(db: sqlite3.Connection) -> None:
    for table, column, decl in MIGRATIONS:
        have = {r[1] for r in db.execute(f"PRAGMA table_info({table})")}
        if column not in have:
            db.execute(f"ALTER TABLE {table} ADD COLUMN {column} {decl}")
    db.execute("CREATE INDEX IF NOT EXISTS runs_protocol ON runs(protocol_id)")


def _next_id(db: sqlite3.Connection, table: str) -> int:
    """One more than any id the table ever used (AUTOINCREMENT never reuses one)."""
    used = db.execute(f"SELECT MAX(id) FROM {table}").fetchone()[0] or 0
    seq = db.execute("SELECT seq FROM sqlite_sequence WHERE name=?", (table,)).fetchone()
    return max(used, seq[0] if seq else 0) + 1


def _recover_interrupted(db: sqlite3.Connection) -> list[int]:
    """Mark runs a crash left ``running`` as ``fail: interrupted`` (data kept); their
    ``ended_at`` is their last telemetry time.  Segments left open are ``unreadable``."""
    ids = [r[0] for r in db.execute("SELECT id FROM runs WHERE status='running'")]
    db.execute("BEGIN IMMEDIATE")
    for run_id in ids:
        db.execute(
            "UPDATE runs SET status='fail', reason='interrupted', "
            "ended_at=COALESCE((SELECT MAX(t_capture) FROM telemetry WHERE run_id=?), started_at), "
            "n_frames=(SELECT COUNT(*) FROM telemetry WHERE run_id=?) WHERE id=?",
            (run_id, run_id, run_id),
        )
        db.execute(
            "INSERT INTO events (run_id, t, kind, severity, message) VALUES (?, ?, ?, ?, ?)",
            (run_id, time.time(), str(EventKind.RUN_INTERRUPTED), str(Severity.ERROR),
             "run left by a crash"),
        )  # fmt: skip
    db.execute("UPDATE video_segments SET status='unreadable' WHERE status='recording'")
    db.execute("COMMIT")
    return ids


def _event_insert(ev: Event) -> tuple[str, tuple[Any, ...]]:
    blob = json.dumps(ev.data) if ev.data is not None else None
    return (
        "INSERT INTO events (id, run_id, t, kind, severity, message, client, data) "
        "VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
        (ev.id, ev.run_id, ev.t, str(ev.kind), str(ev.severity), ev.message, ev.client, blob),
    )


def _run_dict(row: sqlite3.Row) -> dict[str, Any]:
    run = dict(row)
    for key in ("params", "rig", "targets", "waypoints", "tags"):
        run[key] = json.loads(run[key])
    return run


def _event(row: sqlite3.Row) -> Event:
    data = json.loads(row["data"]) if row["data"] else None
    kind, severity = EventKind(row["kind"]), Severity(row["severity"])
    return Event(
        row["id"], row["run_id"], row["t"], kind, severity, row["message"], row["client"], data
    )


__all__ = ["ProtocolTag", "RunStart", "Store", "WriterHealth", "flatten"]
