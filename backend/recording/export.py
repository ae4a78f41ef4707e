"""Telemetry CSV export in bounded memory, from a read-only connection of its own.

Nested values are flattened to dotted columns (``robot.x``, ``target.x``); every header names
its unit in brackets (``distance [px]``, ``speed [µm/s]``, ``stage.plan [ms]``, see
:func:`header`), and the time columns come first: ``seq``, ``t [s]`` since the run's start,
``t_capture [epoch s]`` and ``time_utc [ISO 8601]`` (e.g. ``2026-12-17T16:03:12.345Z``).  The
columns are the union over the run's rows in first-seen order; a value that is null whenever it
is present and has nested columns elsewhere (``robot`` before selection, ``target`` with no
target) gets no column of its own, and ``command`` says ``on`` or ``off``.  The per-frame lists
that only the replay reads (the obstacles) are filed in a column of their own, never read here.
That needs two passes (the columns, then the rows), each in keyset-paged chunks of
``chunk_rows`` rows: no statement stays open between chunks, memory is one chunk whatever the
run's length, and the writer, the control loop and other readers never wait on the export
(WAL readers take no write lock).  Both passes stop at the last row present when the export
began, so a live run's CSV is a consistent snapshot.

The service runs the export in a child process (:func:`stream_telemetry_csv`, which runs this
module as ``python -m backend.recording.export DB RUN_ID`` at a lower CPU priority): parsing
300 k JSON rows in the server's own interpreter would hold its GIL for most of a minute and
triple the control loop's p99.  The child's output is relayed in 64 kB reads, so the server's
memory stays bounded too; a client that goes away kills the child.
"""

from __future__ import annotations

import contextlib
import csv
import functools
import io
import json
import os
import sqlite3
import subprocess
import sys
from collections.abc import Iterator
from datetime import UTC, datetime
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
    db: sqlite3.Connection,
    run_id: int,
    last_rowid: int,
    chunk_rows: int = CHUNK_ROWS,
    overlay: bool = False,
) -> Iterator[list[Any]]:
    """The run's rows ``(rowid, seq, t_capture, data[, overlay])`` by frame ``seq`` (then
    insertion order), ``chunk_rows`` at a time; ``overlay`` adds the per-frame lists, which the
    CSV never reads.

    Keyset paging on ``(seq, rowid)`` walks the ``telemetry_run`` index; paging on rowid alone
    would sort the whole run again for every chunk."""
    after: tuple[int, int] = (-(2**63), 0)
    columns = "rowid, seq, t_capture, data" + (", overlay" if overlay else "")
    while True:
        rows = db.execute(
            f"SELECT {columns} FROM telemetry WHERE run_id=? "
            "AND (seq, rowid) > (?, ?) AND rowid <= ? ORDER BY seq, rowid LIMIT ?",
            (run_id, *after, last_rowid, chunk_rows),
        ).fetchall()
        if not rows:
            return
        yield rows
        after = (rows[-1][1], rows[-1][0])


#: Fields the CSV leaves out should a row hold them: the per-frame lists that only the replay
#: reads (:data:`backend.telemetry.OVERLAY_FIELDS`, filed in a column the export never reads).
NOT_IN_CSV = ("obstacles", "path")
#: Fields whose value, when set, is an object or a point: they get no column of their own
#: unless one holds a scalar (``command: "off"``); a run that never set one has no such column.
NESTED = (
    "robot", "target", "steer_point", "command", "escape_zone", "selection", "policy", "currents",
)  # fmt: skip
#: The columns every CSV starts with (internal keys; headers by :func:`header`).
TIME_COLUMNS = ("seq", "t", "t_capture", "time_utc")
#: Units by flattened key; a key not here is a label, a flag or a count.
UNITS = {
    "t": "s", "t_capture": "epoch s", "time_utc": "ISO 8601",
    "robot.x": "px", "robot.y": "px", "robot.vx": "px/frame", "robot.vy": "px/frame",
    "speed_px_frame": "px/frame", "speed_um_s": "µm/s", "distance": "px",
    "target.0": "px", "target.1": "px", "steer_point.0": "px", "steer_point.1": "px",
    "command.alpha": "rad", "command.beta": "rad", "command.frequency": "Hz",
    "command.amplitude": "mT", "fps": "Hz", "escape_zone.center.0": "px",
    "escape_zone.center.1": "px", "escape_zone.radius": "px", "selection.click.0": "px",
    "selection.click.1": "px", "currents.x": "A", "currents.y": "A", "currents.z": "A",
}  # fmt: skip
#: Keys whose CSV name differs: the unit moved into brackets, a list index became x or y.
RENAMED = {
    "speed_px_frame": "speed_px", "speed_um_s": "speed", "target.0": "target.x",
    "target.1": "target.y", "steer_point.0": "steer_point.x", "steer_point.1": "steer_point.y",
    "escape_zone.center.0": "escape_zone.x", "escape_zone.center.1": "escape_zone.y",
    "selection.click.0": "selection.x", "selection.click.1": "selection.y",
}  # fmt: skip


@functools.lru_cache(maxsize=4096)
def header(key: str) -> str:
    """The CSV header of a flattened key, with its unit: ``distance`` → ``distance [px]``,
    ``stage_ms.plan`` → ``stage.plan [ms]``, ``speed_um_s`` → ``speed [µm/s]``."""
    if key.startswith("stage_ms."):
        return f"stage.{key.removeprefix('stage_ms.')} [ms]"
    name = RENAMED.get(key, key)
    unit = UNITS.get(key)
    return f"{name} [{unit}]" if unit else name


def iso_utc(t: float) -> str:
    """Epoch seconds as ISO 8601 UTC to the millisecond: ``2026-12-17T16:03:12.345Z``."""
    return datetime.fromtimestamp(t, UTC).isoformat(timespec="milliseconds")[:-6] + "Z"


def _cells(data: str) -> dict[str, Cell]:
    """One filed frame's JSON (:class:`backend.telemetry.TelemetryMessage`) as flat cells;
    ``command`` is ``on`` beside its fields, or ``off``."""
    doc = json.loads(data)
    for key in NOT_IN_CSV:
        doc.pop(key, None)
    out: dict[str, Cell] = {}
    _flatten_into(out, doc, "")
    if isinstance(doc.get("command"), dict):  # the coils are on ("off" otherwise); the column
        out["command"] = "on"  # goes before its nested ones, where the frame has them
    return out


def _row(seq: int, t_capture: float, data: str, t0: float) -> dict[str, Cell]:
    """A CSV row: the time columns (``t0`` [epoch s]: the run's start) and the frame's cells."""
    out: dict[str, Cell] = {
        "seq": seq, "t": round(t_capture - t0, 4), "t_capture": t_capture,
        "time_utc": iso_utc(t_capture),
    }  # fmt: skip
    out.update(_cells(data))
    return out


def _parents(seen: dict[str, None]) -> set[str]:
    """Every key that has nested columns (``robot`` for ``robot.x``, ``a`` and ``a.b`` for
    ``a.b.c``), and the :data:`NESTED` fields."""
    return {c[:i] for c in seen for i, ch in enumerate(c) if ch == "."} | set(NESTED)


def _columns(seen: dict[str, None], filled: set[str]) -> list[str]:
    """The columns to write: a key never filled that has nested columns (``robot`` while
    unselected, beside ``robot.x``) is dropped, so no column is always empty twice over; one
    that is kept (``command``) comes just before its nested columns."""
    parents = _parents(seen)
    keys = [c for c in seen if c in TIME_COLUMNS or c not in parents or c in filled]
    for parent in [k for k in keys if k in parents]:  # kept: its nested columns follow it
        group = [k for k in keys if k == parent or k.startswith(f"{parent}.")]
        at = min(keys.index(k) for k in group)
        keys = [k for k in keys if k not in group]
        keys[at:at] = [parent, *(k for k in group if k != parent)]
    return keys


def _scan(rows: list[Any], seen: dict[str, None], filled: set[str], parents: set[str]) -> set[str]:
    """The column pass over one chunk: new columns into ``seen``, and the keys with nested
    columns that hold a value somewhere into ``filled``; the parents known so far back."""
    for _, _, _, data in rows:
        cells = _cells(data)
        if len(seen.keys() | cells.keys()) != len(seen):  # a column first seen here (rare)
            seen.update(dict.fromkeys(cells))
            parents = _parents(seen)
        filled.update(k for k in parents if cells.get(k) is not None)
    return parents


def _start_time(db: sqlite3.Connection, run_id: int) -> float | None:
    row = db.execute("SELECT started_at FROM runs WHERE id=?", (run_id,)).fetchone()
    return None if row is None else float(row[0])


def iter_telemetry_csv(path: Path, run_id: int, chunk_rows: int = CHUNK_ROWS) -> Iterator[str]:
    """The run's telemetry as CSV text, one chunk of rows per item (header first)."""
    db = open_read_only(path)
    try:
        last = db.execute("SELECT MAX(rowid) FROM telemetry WHERE run_id=?", (run_id,))
        last_rowid = last.fetchone()[0] or 0
        t0 = _start_time(db, run_id)
        seen: dict[str, None] = dict.fromkeys(TIME_COLUMNS)
        filled: set[str] = set()
        parents: set[str] = set(NESTED)
        for rows in telemetry_chunks(db, run_id, last_rowid, chunk_rows):
            t0 = rows[0][2] if t0 is None else t0
            parents = _scan(rows, seen, filled, parents)
        keys = _columns(seen, filled)
        out = io.StringIO()
        csv.writer(out).writerow([header(k) for k in keys])
        yield _take(out)
        writer = csv.DictWriter(out, fieldnames=keys, extrasaction="ignore")
        for rows in telemetry_chunks(db, run_id, last_rowid, chunk_rows):
            writer.writerows(_row(seq, t, data, t0 or 0.0) for _, seq, t, data in rows)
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
