"""Telemetry CSV export in bounded memory, from a read-only connection of its own.

Nested values are flattened to dotted columns (``robot.x``, ``target.0``); the columns are the
union over the run's rows in first-seen order, after ``seq`` and ``t_capture``.  That needs two
passes (the columns, then the rows), each in keyset-paged chunks of ``chunk_rows`` rows: no
statement stays open between chunks, memory is one chunk whatever the run's length, and the
writer, the control loop and other readers never wait on the export (WAL readers take no write
lock).  Both passes stop at the last row present when the export began, so a live run's CSV
is a consistent snapshot.
"""

from __future__ import annotations

import csv
import io
import json
import sqlite3
from collections.abc import Iterator
from pathlib import Path
from typing import Any

CHUNK_ROWS = 2000


def open_read_only(path: Path) -> sqlite3.Connection:
    """A read-only connection (``mode=ro``): it can never take the database's write lock."""
    db = sqlite3.connect(f"{path.resolve().as_uri()}?mode=ro", uri=True, check_same_thread=False)
    db.execute("PRAGMA query_only=ON")
    return db


def flatten(value: Any, prefix: str = "") -> dict[str, Any]:
    """``{"robot": {"x": 1}}`` → ``{"robot.x": 1}``; lists become ``key.0``, ``key.1`` …"""
    if isinstance(value, dict):
        items: Any = value.items()
    elif isinstance(value, list | tuple):
        items = enumerate(value)
    else:
        return {prefix: value}
    out: dict[str, Any] = {}
    for key, item in items:
        out.update(flatten(item, f"{prefix}.{key}" if prefix else str(key)))
    return out


def telemetry_chunks(
    db: sqlite3.Connection, run_id: int, last_rowid: int, chunk_rows: int = CHUNK_ROWS
) -> Iterator[list[Any]]:
    """The run's rows by frame ``seq`` (then insertion order), ``chunk_rows`` at a time.

    Keyset paging on ``(seq, rowid)`` walks the ``telemetry_run`` index; paging on rowid alone
    would sort the whole run again for every chunk."""
    after: tuple[int, int] = (-(2**63), 0)
    while True:
        rows = db.execute(
            "SELECT rowid, seq, t_capture, data FROM telemetry WHERE run_id=? "
            "AND (seq, rowid) > (?, ?) AND rowid <= ? ORDER BY seq, rowid LIMIT ?",
            (run_id, *after, last_rowid, chunk_rows),
        ).fetchall()
        if not rows:
            return
        yield rows
        after = (rows[-1][1], rows[-1][0])


def _row(seq: int, t_capture: float, data: str) -> dict[str, Any]:
    return flatten({"seq": seq, "t_capture": t_capture, **json.loads(data)})


def iter_telemetry_csv(path: Path, run_id: int, chunk_rows: int = CHUNK_ROWS) -> Iterator[str]:
    """The run's telemetry as CSV text, one chunk of rows per item (header first)."""
    db = open_read_only(path)
    try:
        last = db.execute("SELECT MAX(rowid) FROM telemetry WHERE run_id=?", (run_id,))
        last_rowid = last.fetchone()[0] or 0
        columns: dict[str, None] = {"seq": None, "t_capture": None}
        for rows in telemetry_chunks(db, run_id, last_rowid, chunk_rows):
            for _, seq, t, data in rows:
                columns.update(dict.fromkeys(_row(seq, t, data)))
        out = io.StringIO()
        writer = csv.DictWriter(out, fieldnames=list(columns), extrasaction="ignore")
        writer.writeheader()
        yield _take(out)
        for rows in telemetry_chunks(db, run_id, last_rowid, chunk_rows):
            writer.writerows(_row(seq, t, data) for _, seq, t, data in rows)
            yield _take(out)
    finally:
        db.close()


def _take(out: io.StringIO) -> str:
    text = out.getvalue()
    out.seek(0)
    out.truncate()
    return text
