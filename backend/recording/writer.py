"""The store's writer thread: every SQLite write of the service goes through here.

Callers (the control loop, the web threads) only append to one of two bounded in-memory
queues and return: ``records`` (runs, events, video segments) and ``rows`` (per-frame
telemetry).  The queues' lock is held for an append or a pop, never across a SQLite call, so
nothing that touches the disk can make a caller wait.

The writer takes what is queued (records first, then up to ``batch_rows`` rows once they are
due) and commits it in one transaction.  When the commit fails (``database is locked`` from
another process' ``BEGIN EXCLUSIVE``, ``database or disk is full``, an ``OSError``) the batch
goes back to the front of its queue and is retried with a growing pause (``RETRY_S`` up to
``MAX_RETRY_S``), so a lock held for a few seconds loses nothing.  While the queues are full,
new items are *dropped* (counted in ``dropped``) and the runs they belonged to are marked
``recording = 'degraded'``; that mark is written with the next transaction that succeeds.

**The rule: recording never stops a run.**  The coils' safety does not depend on the disk, so
a run whose recording fails keeps going; its record says ``degraded``, :attr:`Writer.health`
says why (the runner turns it into ``RunnerStatus.recording_ok`` and one event per change),
and the operator decides.  Only what a run *cannot start without* is refused before the
coils are driven: a disk below the free-space floor (:mod:`backend.recording.retention`).
"""

from __future__ import annotations

import logging
import sqlite3
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

log = logging.getLogger(__name__)

#: First pause after a failed commit [s]; doubles per failure up to ``MAX_RETRY_S``.
RETRY_S = 0.1
MAX_RETRY_S = 2.0
#: How long the writer waits for another connection's write lock before it gives up [s].
BUSY_TIMEOUT_MS = 200
TELEMETRY_INSERT = (
    "INSERT INTO telemetry (run_id, seq, t_capture, data, overlay) VALUES (?, ?, ?, ?, ?)"
)


@dataclass(frozen=True, slots=True)
class Write:
    """One statement; ``run_id`` names the run whose recording it is part of (if any)."""

    sql: str
    args: tuple[Any, ...]
    run_id: int | None = None


@dataclass(frozen=True, slots=True)
class WriterHealth:
    """What the last commit did: ``ok`` is False from a failed commit until one succeeds."""

    ok: bool = True
    reason: str | None = None
    dropped: int = 0  # items dropped since the store opened
    failures: int = 0  # commits that failed since the store opened


class Writer:
    """Owns the write connection and the thread that commits the queues."""

    def __init__(
        self,
        db: sqlite3.Connection,
        batch_rows: int = 50,
        flush_s: float = 1.0,
        max_rows: int = 20_000,
        max_records: int = 20_000,
    ) -> None:
        self._db = db
        self._db.execute(f"PRAGMA busy_timeout={BUSY_TIMEOUT_MS}")
        self._batch_rows, self._flush_s = batch_rows, flush_s
        self._max_rows, self._max_records = max_rows, max_records
        self._cond = threading.Condition()
        self._rows: deque[Write] = deque()
        self._records: deque[Write] = deque()
        self._degraded: set[int] = set()  # runs whose 'degraded' mark is not written yet
        self.degraded_runs: set[int] = set()  # every run this writer marked degraded
        self._flush_wanted = False
        self._closing = False
        self._queued = 0  # items accepted so far (ticket counter for :meth:`sync`)
        self._done = 0  # items committed or dropped so far
        self._first_row_t: float | None = None
        self.health = WriterHealth()
        self.transactions = 0
        self.before_commit: Callable[[], None] | None = None  # test hook (fault injection)
        self._thread = threading.Thread(target=self._work, name="store-writer", daemon=True)
        self._thread.start()

    # -- any thread: never blocks on I/O ----------------------------------------------------

    def put_row(self, write: Write) -> None:
        self._put(self._rows, self._max_rows, write)

    def put_record(self, write: Write, flush_rows: bool = False) -> None:
        """Queue a record; ``flush_rows`` commits the rows queued before it in the same
        transaction (a run's end counts its frames)."""
        with self._cond:
            self._flush_wanted = self._flush_wanted or flush_rows
        self._put(self._records, self._max_records, write)

    def _put(self, queue: deque[Write], limit: int, write: Write) -> None:
        with self._cond:
            if self._closing or len(queue) >= limit:
                self._drop([write], "the recording queue is full")
                return
            queue.append(write)
            self._queued += 1
            if queue is self._rows and self._first_row_t is None:
                self._first_row_t = time.monotonic()
            due = queue is self._records or len(self._rows) >= self._batch_rows
            if due:
                self._cond.notify()

    def mark_degraded(self, run_id: int, reason: str) -> None:
        """Mark ``run_id``'s recording degraded (written with the next commit)."""
        with self._cond:
            if run_id not in self.degraded_runs:
                log.warning("run %d: recording degraded: %s", run_id, reason)
            self.degraded_runs.add(run_id)
            self._degraded.add(run_id)
            self._cond.notify()

    def sync(self, timeout: float) -> bool:
        """Commit everything queued so far; wait at most ``timeout`` s (False if not done)."""
        deadline = time.monotonic() + timeout
        with self._cond:
            ticket = self._queued
            self._flush_wanted = True
            self._cond.notify_all()
            while self._done < ticket:
                left = deadline - time.monotonic()
                if left <= 0 or not self._thread.is_alive():
                    return False
                self._cond.wait(left)
        return True

    def close(self, timeout: float = 5.0) -> None:
        """Commit what is queued (for at most ``timeout`` s), then stop and close."""
        self.sync(timeout)
        with self._cond:
            self._closing = True
            self._cond.notify_all()
        self._thread.join(timeout)
        if self._thread.is_alive():
            log.error("the store writer did not finish in %.1f s; queued items are lost", timeout)
            return
        self._db.close()

    @property
    def pending(self) -> int:
        return len(self._rows) + len(self._records)

    # -- the writer thread ------------------------------------------------------------------

    def _drop(self, writes: Sequence[Write], reason: str) -> None:
        """Count ``writes`` as lost and degrade their runs (caller holds ``_cond``)."""
        h = self.health
        self.health = WriterHealth(False, h.reason or reason, h.dropped + len(writes), h.failures)
        for run_id in {w.run_id for w in writes if w.run_id is not None}:
            self.degraded_runs.add(run_id)
            self._degraded.add(run_id)

    def _take(self) -> tuple[list[Write], list[Write], set[int]] | None:
        """Wait for work; None when closing with nothing left."""
        with self._cond:
            while True:
                rows_due = self._rows and (
                    self._flush_wanted
                    or self._closing
                    or len(self._rows) >= self._batch_rows
                    or time.monotonic() - (self._first_row_t or 0.0) >= self._flush_s
                )
                if self._records or rows_due or self._degraded:
                    break
                if self._closing:
                    return None
                if self._flush_wanted:  # nothing queued: a sync is already satisfied
                    self._flush_wanted = False
                    self._cond.notify_all()
                wait = None
                if self._rows:
                    age = time.monotonic() - (self._first_row_t or 0.0)
                    wait = max(self._flush_s - age, 0.001)
                self._cond.wait(wait)
            records = list(self._records)
            self._records.clear()
            rows = list(self._rows) if rows_due else []
            if rows_due:
                self._rows.clear()
                self._first_row_t = None
            marks = set(self._degraded)
            self._degraded.clear()
            self._flush_wanted = False  # everything queued until now is in this batch
            return records, rows, marks

    def _work(self) -> None:
        pause = RETRY_S
        while (work := self._take()) is not None:
            records, rows, marks = work
            try:
                self._commit(records, rows, marks)
            except (sqlite3.Error, OSError) as exc:
                self._failed(records, rows, marks, exc)
                if self._wait_retry(pause):
                    self._give_up()
                    return
                pause = min(pause * 2, MAX_RETRY_S)
                continue
            pause = RETRY_S
            self._succeeded(len(records) + len(rows))

    def _commit(self, records: list[Write], rows: list[Write], marks: set[int]) -> None:
        if self.before_commit is not None:
            self.before_commit()
        db = self._db
        db.execute("BEGIN IMMEDIATE")
        try:  # rows first: a run's end (a record) counts the rows queued before it
            db.executemany(TELEMETRY_INSERT, [w.args for w in rows])
            for w in records:
                db.execute(w.sql, w.args)
            db.executemany("UPDATE runs SET recording='degraded' WHERE id=?", [(r,) for r in marks])
            db.execute("COMMIT")
        except BaseException:
            if db.in_transaction:
                db.execute("ROLLBACK")
            raise
        self.transactions += 1

    def _failed(
        self, records: list[Write], rows: list[Write], marks: set[int], exc: Exception
    ) -> None:
        reason = f"{type(exc).__name__}: {exc}"
        with self._cond:
            first = self.health.ok
            h = self.health
            self.health = WriterHealth(False, reason, h.dropped, h.failures + 1)
            self._records.extendleft(reversed(records))  # retried first, in order
            self._rows.extendleft(reversed(rows))
            if rows:
                self._first_row_t = 0.0  # due again at once, after the pause
            self._degraded |= marks
        if first:
            log.error("store writes fail (%s); retrying, queued items kept until full", reason)

    def _succeeded(self, n: int) -> None:
        with self._cond:
            self._done += n
            if not self.health.ok:
                log.warning("store writes succeed again (%d dropped)", self.health.dropped)
                self.health = WriterHealth(True, None, self.health.dropped, self.health.failures)
            self._cond.notify_all()

    def _wait_retry(self, pause: float) -> bool:
        """Pause before a retry; True when the store is closing (then stop retrying)."""
        with self._cond:
            self._cond.wait_for(lambda: self._closing, pause)
            return self._closing

    def _give_up(self) -> None:
        with self._cond:
            lost = list(self._records) + list(self._rows)
            self._records.clear()
            self._rows.clear()
            self._drop(lost, self.health.reason or "closing")
            self._done = self._queued
            self._cond.notify_all()
        if lost:
            log.error("store closed with %d items that could not be written", len(lost))
        self._db.close()


def open_write_connection(path: Path) -> sqlite3.Connection:
    """The writer's connection (autocommit mode: the writer opens its own transactions)."""
    db = sqlite3.connect(path, check_same_thread=False, isolation_level=None)
    db.execute("PRAGMA journal_mode=WAL")
    db.execute("PRAGMA synchronous=NORMAL")
    return db
