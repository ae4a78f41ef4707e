"""Issue 13's blockers, all at once against an app served by :mod:`benchmarks._served`;
shared by ``parkour bench safety`` and ``tests/backend/test_fault_injection.py``.

:class:`Blockers`: a full disk (a real ``SQLITE_FULL`` and ``ENOSPC`` from the frame archive),
another connection holding the database's write lock, a ``/ws`` ping flood and a CSV export of
an old run (both from a child process, :data:`ATTACKER`, so their client side costs the
server's interpreter nothing), and real TCP ``/ws`` clients that do the handshake and never
read again, so the server's send buffers fill (:func:`server_ends` reads the server's ends of
them from ``/proc/net/tcp``).

Product code only (no ``tests`` import).
"""

from __future__ import annotations

import errno
import io
import json
import socket
import sqlite3
import subprocess
import sys
from collections.abc import Callable
from contextlib import ExitStack
from pathlib import Path
from typing import TYPE_CHECKING

from benchmarks._served import STALLED_CLIENTS, poll

if TYPE_CHECKING:
    from backend.recording.store import Store
    from backend.service.core import Service

EXPORT_ROWS = 30_000
ESTABLISHED = "01"
OPEN_STATES = {"01", "04", "05", "06", "08", "09", "0B"}  # /proc/net/tcp: not yet gone
HANDSHAKE = (
    "GET /ws HTTP/1.1\r\nHost: {address}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
    "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n"
)

# The ping flood and the CSV export, from a child process: "ready" once imported, starts on one
# line of stdin, stops on the next and prints its counts as one JSON line.  The flooder is the
# cheapest client there is (a raw socket writing pre-masked ping frames, never reading), so the
# server does all the work; closed, it reconnects at once (and is refused: its address is
# barred from /ws for a while).  With ``repeat`` 1 the export starts again when it ends, until
# the stop line; ``exports`` counts the finished ones.
ATTACKER = r"""
import asyncio, json, os, socket, sys, threading
import httpx

address, run_id, repeat, handshake = sys.argv[1], int(sys.argv[2]), sys.argv[3] == "1", sys.argv[4]
host, port = address.split(":")
HANDSHAKE = handshake.format(address=address).encode()
PING, MASK = b'{"op": "ping"}', os.urandom(4)
FRAME = bytes([0x81, 0x80 | len(PING)]) + MASK + bytes(b ^ MASK[i % 4] for i, b in enumerate(PING))
counts = {"sent": 0, "closed": 0, "refused": 0, "lines": 0, "exports": 0}
stop = threading.Event()

def flood():
    blob = FRAME * 1000
    while not stop.is_set():
        try:
            s = socket.create_connection((host, int(port)), timeout=30)
            s.sendall(HANDSHAKE)
            if s.recv(12) != b"HTTP/1.1 101":
                raise ConnectionRefusedError("no upgrade")
        except OSError:  # barred: reset before its handshake was parsed
            counts["refused"] += 1
            continue
        with s:
            s.settimeout(1.0)  # the server stopped reading: go again
            try:
                while not stop.is_set():
                    s.sendall(blob)
                    counts["sent"] += 1000
            except OSError:
                counts["closed"] += 1

async def export():
    async with httpx.AsyncClient(base_url=f"http://{address}", timeout=120) as http:
        while True:
            async with http.stream("GET", f"/api/runs/{run_id}/telemetry.csv") as r:
                async for text in r.aiter_text():
                    counts["lines"] += text.count("\n")
            counts["exports"] += 1
            if not repeat or stop.is_set():
                return

print("ready", flush=True)
sys.stdin.readline()
flooder = threading.Thread(target=flood, daemon=True)
flooder.start()
exporter = threading.Thread(target=lambda: asyncio.run(export()), daemon=True)
exporter.start()
sys.stdin.readline()
stop.set()
flooder.join(60)
exporter.join(120)
print(json.dumps(counts), flush=True)
"""


def stalled_client(address: str) -> socket.socket:
    """A ``/ws`` client that does the handshake over TCP, then never reads again."""
    host, port = address.split(":")
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    sock.settimeout(10)
    sock.connect((host, int(port)))
    sock.sendall(HANDSHAKE.format(address=address).encode())
    if sock.recv(12) != b"HTTP/1.1 101":
        sock.close()
        raise ConnectionError("the server refused a /ws handshake")
    return sock


def server_ends(server_port: int, client_ports: set[int]) -> dict[int, tuple[str, int]]:
    """client port → (TCP state, bytes in the send queue) of the server's end, /proc/net/tcp."""
    ends = {}
    for line in Path("/proc/net/tcp").read_text().splitlines()[1:]:
        fields = line.split()
        local, remote = int(fields[1].split(":")[1], 16), int(fields[2].split(":")[1], 16)
        if local == server_port and remote in client_ports:
            ends[remote] = (fields[3], int(fields[4].split(":")[0], 16))
    return ends


def all_stalled(ends: dict[int, tuple[str, int]], n: int) -> bool:
    return len(ends) == n and all(s == ESTABLISHED and queued > 0 for s, queued in ends.values())


def reap(proc: subprocess.Popen[str]) -> None:
    if proc.poll() is None:
        proc.kill()
    proc.wait(10)
    for pipe in (proc.stdin, proc.stdout):
        if pipe is not None:
            pipe.close()


def fill_the_disk(store: Store) -> None:
    """From the store's next commit on, its database cannot grow: a real ``SQLITE_FULL``
    ("database or disk is full"), set on the writer's own thread."""
    writer = store._writer

    def full() -> None:
        pages = writer._db.execute("PRAGMA page_count").fetchone()[0]
        writer._db.execute(f"PRAGMA max_page_count={pages}")
        writer.before_commit = None

    writer.before_commit = full


def space_comes_back(store: Store) -> None:
    writer = store._writer

    def room() -> None:
        writer._db.execute("PRAGMA max_page_count=1073741823")
        writer.before_commit = None

    writer.before_commit = room


def _enospc(fd: io.FileIO, data: bytes) -> None:
    raise OSError(errno.ENOSPC, "No space left on device")


class Blockers:
    """Every blocker of issue 13 against the served ``svc`` at ``address``, put in place one
    by one (:meth:`fill_disk`, :meth:`lock`, :meth:`stall`, :meth:`attack`; or :meth:`all`)
    and taken away by :meth:`stop_attack` and :meth:`clear`; ``stack`` closes what is left.

    The attacker child is started (imported, waiting) at once, so that its start-up does not
    fall into a quiet window; it exports ``export_run`` (again and again with ``repeat``)."""

    def __init__(
        self,
        stack: ExitStack,
        address: str,
        svc: Service,
        export_run: int,
        stalled: int = STALLED_CLIENTS,
        repeat: bool = False,
    ) -> None:
        self.address, self.svc, self.n_stalled, self._stack = address, svc, stalled, stack
        self.server_port = int(address.split(":")[1])
        self.ports: set[int] = set()
        self._sockets = stack.enter_context(ExitStack())
        self._lock: sqlite3.Connection | None = None
        self._archive_write: Callable[[io.FileIO, bytes], None] | None = None
        args = [address, str(export_run), str(int(repeat)), HANDSHAKE]
        self.proc = subprocess.Popen(
            [sys.executable, "-c", ATTACKER, *args],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
        )  # fmt: skip
        stack.callback(reap, self.proc)
        assert self.proc.stdout is not None
        if self.proc.stdout.readline() != "ready\n":
            raise RuntimeError("the attacker child did not start")

    def fill_disk(self) -> None:
        """The disk is full: ``SQLITE_FULL`` at the store's next commit (waited for), ``ENOSPC``
        from the frame archive."""
        from backend.recording import frame_archive

        self._archive_write = frame_archive._write_all
        fill_the_disk(self.svc.store)
        frame_archive._write_all = _enospc
        self._stack.callback(setattr, frame_archive, "_write_all", self._archive_write)
        poll(lambda: self.svc.store.health.failures > 0, 30, "the store to fail on a full disk")

    def lock(self) -> None:
        """Another connection takes the database's write lock (a backup tool, say)."""
        self._lock = sqlite3.connect(self.svc.store.path, timeout=30, isolation_level=None)
        self._stack.callback(self._lock.close)
        self._lock.execute("BEGIN EXCLUSIVE")

    def stall(self) -> None:
        """The stalled clients connect; returns once the server has bytes queued for each."""
        connect = stalled_client
        socks = [self._sockets.enter_context(connect(self.address)) for _ in range(self.n_stalled)]
        self.ports = {s.getsockname()[1] for s in socks}
        poll(self.stalled, 30, f"{self.n_stalled} stalled /ws clients")

    def attack(self) -> None:
        """The ping flood and the CSV export start (in the child)."""
        self._order()

    def all(self) -> None:
        """Every blocker, in the order of the issue."""
        self.fill_disk()
        self.lock()
        self.stall()
        self.attack()

    def stalled(self) -> bool:
        """Every stalled client is still connected, with bytes queued for it."""
        return all_stalled(server_ends(self.server_port, self.ports), self.n_stalled)

    def gone(self) -> bool:
        """The server has reset every stalled client."""
        return (
            not {st for st, _ in server_ends(self.server_port, self.ports).values()} & OPEN_STATES
        )

    def hang_up(self) -> None:
        """The stalled clients close their ends (the server's send timeout did not)."""
        self._sockets.close()

    def stop_attack(self) -> None:
        """The flood stops; the export runs to its end (:meth:`counts` waits for it)."""
        self._order()

    def counts(self, timeout: float = 200.0) -> dict[str, int]:
        """The attacker's counts: ping frames ``sent``, connections ``closed`` by the server,
        reconnections ``refused``, CSV ``lines`` read and ``exports`` finished; ``timeout``
        [s] is a freeze bound beyond the attacker's own joins (60 s flood, 120 s export: a
        loaded machine exports slowly)."""
        out, _ = self.proc.communicate(timeout=timeout)
        counts: dict[str, int] = json.loads(out.splitlines()[-1])
        return counts

    def clear(self) -> None:
        """The write lock is released and the disk has room again (the archive writes)."""
        from backend.recording import frame_archive

        if self._lock is not None:
            self._lock.execute("ROLLBACK")
        space_comes_back(self.svc.store)
        if self._archive_write is not None:
            setattr(frame_archive, "_write_all", self._archive_write)  # noqa: B010 (mypy)

    def _order(self) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.write("\n")
        self.proc.stdin.flush()
