"""Telemetry CSV export in bounded memory, from a read-only connection of its own.

Nested values are flattened to dotted columns (``robot.x``, ``target.0``); the columns are the
union over the run's rows in first-seen order, after ``seq`` and ``t_capture``.  That needs two
passes (the columns, then the rows), each in keyset-paged chunks of ``chunk_rows`` rows: no
statement stays open between chunks, memory is one chunk whatever the run's length, and the
writer, the control loop and other readers never wait on the export (WAL readers take no write
lock).  Both passes stop at the last row present when the export began, so a live run's CSV
is a consistent snapshot.

The service runs the export in a child process (:func:`stream_telemetry_csv`, which runs this
module as ``python -m backend.recording.export DB RUN_ID`` at a lower CPU priority): parsing
300 k JSON rows in the server's own interpreter would hold its GIL for most of a minute and
triple the control loop's p99.  The child's output is relayed in 64 kB reads, so the server's
memory stays bounded too; a client that goes away kills the child.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import os
import sqlite3
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any, cast

from pydantic import JsonValue

CHUNK_ROWS = 2000


def open_read_only(path: Path) -> sqlite3.Connection:
    """A read-only connection (``mode=ro``): it can never take the database's write lock."""
    db = sqlite3.connect(f"{path.resolve().as_uri()}?mode=ro", uri=True, check_same_thread=False)
    db.execute("PRAGMA query_only=ON")
    return db


#: One CSV cell before formatting.
Cell = str | int | float | bool | None


def flatten(value: JsonValue, prefix: str = "") -> dict[str, Cell]:
    """``{"robot": {"x": 1}}`` → ``{"robot.x": 1}``; lists become ``key.0``, ``key.1`` …"""
    out: dict[str, Cell] = {}
    _flatten_into(out, value, prefix)
    return out


def _flatten_into(out: dict[str, Cell], value: JsonValue, prefix: str) -> None:
    if isinstance(value, dict):
        for key, item in value.items():
            name = f"{prefix}.{key}" if prefix else str(key)
            if isinstance(item, dict | list | tuple):
                _flatten_into(out, item, name)
            else:
                out[name] = item
    elif isinstance(value, list | tuple):
        for i, item in enumerate(value):
            _flatten_into(out, item, f"{prefix}.{i}" if prefix else str(i))
    else:
        out[prefix] = value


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


def _row(seq: int, t_capture: float, data: str) -> dict[str, Cell]:
    """One filed frame (:class:`backend.telemetry.TelemetryMessage` JSON) as CSV cells."""
    out: dict[str, Cell] = {"seq": seq, "t_capture": t_capture}
    _flatten_into(out, json.loads(data), "")
    return out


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


#: The export child's CPU priority increment (``nice``): the control loop wins the CPU.
CHILD_NICE = 10
READ_BYTES = 65536


class ExportFailed(RuntimeError):
    """The export child exited with an error (the streamed response is cut short)."""


def stream_telemetry_csv(path: Path, run_id: int) -> Iterator[bytes]:
    """The run's CSV as UTF-8 bytes, produced by a child process (see the module docstring)."""
    cmd = [sys.executable, "-m", "backend.recording.export", str(path), str(run_id)]
    proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE)
    stdout = cast(io.BufferedReader, proc.stdout)
    try:
        while chunk := stdout.read1(READ_BYTES):
            yield chunk
        if proc.wait() != 0:
            raise ExportFailed(f"the CSV export of run {run_id} exited with {proc.returncode}")
    finally:
        if proc.poll() is None:  # the client went away: stop the child
            proc.kill()
            proc.wait()
        stdout.close()


def main(argv: list[str]) -> int:
    """``python -m backend.recording.export DB RUN_ID``: the run's CSV on stdout."""
    with contextlib.suppress(OSError):
        os.nice(CHILD_NICE)
    out = sys.stdout.buffer
    for text in iter_telemetry_csv(Path(argv[0]), int(argv[1])):
        out.write(text.encode())
    out.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
