"""The served app of issue 13's scenario (:mod:`benchmarks._blockers`), shared by
``parkour bench safety`` and ``tests/backend/test_fault_injection.py``: a sim rig served by a
real uvicorn on 127.0.0.1 (``ws=AbortableWebSockets``, as ``parkour serve`` runs it), a run,
an old run to export, and the probes: :func:`cycles_during` (loop cycle times [ms]),
:func:`watch_zero` and :func:`press_estop` (request → the coil driver's zero with the E-stop
latched, and → the answer [ms]).

Product code only (no ``tests`` import): the tests use it with a rig of their own.
"""

from __future__ import annotations

import dataclasses
import socket
import sqlite3
import statistics
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import httpx
    from fastapi import FastAPI

    from backend.recording.store import Store
    from backend.rig import Rig
    from backend.service.core import Service
    from backend.settings import Settings
    from hardware.sim.world import World

CAMERA_FPS = 100.0  # the scenario's camera: a window of 600 cycles lasts 6 s
STALL_S = 12.0  # the server's send timeout [s]: longer than the faulty window
STALLED_CLIENTS = 200
OP = {"X-Client-Id": "op1"}
VIEWER = {"X-Client-Id": "viewer"}


def poll(fn: Callable[[], Any], timeout: float = 15.0, what: str = "the condition") -> Any:
    """``fn()`` once it is truthy, checked every 50 ms; TimeoutError after ``timeout`` [s]."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if value := fn():
            return value
        time.sleep(0.05)
    raise TimeoutError(f"timed out after {timeout:g} s waiting for {what}")


def p99(xs: list[float]) -> float:
    return statistics.quantiles(xs, n=100)[98]


@dataclasses.dataclass(frozen=True)
class Window:
    """``n`` consecutive loop cycles: their times [ms] and the wall time they spanned [s]."""

    cycle_ms: list[float]
    wall_s: float

    @property
    def fps(self) -> float:
        return len(self.cycle_ms) / self.wall_s


def cycles_during(svc: Service, n: int) -> Window:
    """The next ``n`` loop cycles (waits on the loop's own progress)."""
    start, t0 = len(svc.runner.cycle_ms), time.monotonic()
    poll(lambda: len(svc.runner.cycle_ms) >= start + n, 60, f"{n} loop cycles")
    return Window(list(svc.runner.cycle_ms)[start : start + n], time.monotonic() - t0)


def at_fps(world: World, fps: float = CAMERA_FPS) -> World:
    """``world`` with its camera (and physics step) at ``fps`` [Hz]."""
    world.robot.scale = dataclasses.replace(world.robot.scale, dt_s=1 / fps)
    return world


def small_world(seed: int = 0) -> World:
    """A 400×300 px open field at :data:`CAMERA_FPS`: robot R = 8 px upper left, the goal lower
    right, two static cells (with two drifting ones, the product tracker lost the robot for
    good in one bench run)."""
    from hardware.sim.scenes import open_field

    scene = open_field(
        seed, name="safety", size=(400, 300), n_dynamic=0, n_static=2,
        radius_range=(12.0, 20.0), robot_radius=8.0, robot_speed=2.0,
    )  # fmt: skip
    return at_fps(scene.world)


def sim_rig(settings: Settings) -> Rig:
    """The product sim rig (camera, coils, the settings' pipeline) on :func:`small_world`."""
    from backend.rig import build_sim_rig

    return build_sim_rig(settings, small_world(settings.sim_seed))


def start_and_goal(svc: Service) -> tuple[tuple[float, float], tuple[float, float]]:
    """The sim world's robot, where it is now, and its first target [px]."""
    snap = _world(svc).snapshot()
    robot, goal = snap.robot_pos, snap.targets[0]
    return (float(robot[0]), float(robot[1])), (float(goal[0]), float(goal[1]))


def select_robot(http: httpx.Client, svc: Service) -> None:
    """The operator clicks the robot where the sim world has it (after a loss, say)."""
    x, y = (float(v) for v in _world(svc).snapshot().robot_pos)
    r = http.post("/api/robot", json={"x": x, "y": y})
    assert r.is_success, r.text


def _world(svc: Service) -> World:
    if svc.rig.world is None:
        raise ValueError("the scenario needs a simulated rig")
    return svc.rig.world


@contextmanager
def uvicorn_in_thread(app: FastAPI, **config: Any) -> Iterator[str]:
    """A real uvicorn serving ``app`` on 127.0.0.1 from a thread; yields ``"host:port"``.

    The listening socket's send buffer is small and fixed (inherited by every connection, so
    the kernel does not autotune it), which fills a stalled client's buffer fast."""
    import uvicorn

    cfg = uvicorn.Config(app, log_level="warning", ws_per_message_deflate=False, **config)
    listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    listener.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 32768)
    listener.bind(("127.0.0.1", 0))
    srv = uvicorn.Server(cfg)
    thread = threading.Thread(target=srv.run, kwargs={"sockets": [listener]}, daemon=True)
    thread.start()
    deadline = time.monotonic() + 30
    while not srv.started and time.monotonic() < deadline:
        if not thread.is_alive():
            raise RuntimeError("uvicorn stopped while starting")
        time.sleep(0.02)
    if not srv.started:
        raise TimeoutError("uvicorn did not start within 30 s")
    try:
        yield f"127.0.0.1:{listener.getsockname()[1]}"
    finally:
        srv.should_exit = True
        thread.join(15)
        listener.close()


@contextmanager
def served(
    tmp: Path,
    rig: Callable[[Settings], Rig] = sim_rig,
    stalled: int = STALLED_CLIENTS,
    stall_s: float = STALL_S,
    **settings: Any,
) -> Iterator[tuple[str, Service]]:
    """The app on ``rig(settings)``, served as ``parkour serve`` serves it, with room for
    ``stalled`` clients and a send timeout of ``stall_s`` [s]; yields its address and service."""
    from backend.service import create_app
    from backend.service.ws import AbortableWebSockets
    from backend.settings import Settings

    config = Settings(
        data_dir=tmp, frontend_dir=tmp / "none", record_video=False,
        lease_ttl_s=3600,  # the scenario's operator sends no heartbeat: the run must not pause
        ws_max_clients=stalled + 16, ws_send_timeout_s=stall_s, **settings,
    )  # fmt: skip
    app = create_app(config, rig(config))
    ws = {
        "ws": AbortableWebSockets.for_settings(config),
        "ws_max_size": config.ws_max_message_bytes,
    }
    with uvicorn_in_thread(app, **ws) as address:
        yield address, app.state.service


def start_run(http: httpx.Client, robot: tuple[float, float], targets: list[Any]) -> int:
    """Lease, robot, targets visited in a loop (so the run never ends by itself), run."""
    lease = http.post("/api/lease", json={})
    assert lease.status_code == 200, lease.text
    params = http.get("/api/params").json()
    assert http.put("/api/params", json={**params, "loop_targets": True}).is_success
    assert http.post("/api/robot", json={"x": robot[0], "y": robot[1]}).is_success
    for x, y in targets:
        r = http.post("/api/targets", json={"x": x, "y": y})
        assert r.status_code == 200, r.text
    return run(http)


def run(http: httpx.Client, **body: Any) -> int:
    """Start a run (``body``: its kind, note) and return its id."""
    r = http.post("/api/runs", json=body)
    assert r.status_code == 201, r.text
    run_id: int = r.json()["run_id"]
    return run_id


def insert_run(store: Store, rows: int) -> int:
    """An old finished run of ``rows`` telemetry rows (for the export); returns its id once
    it is committed.  The run's record goes through the store, its rows (one row as the store
    files it, repeated) straight into the database: 30 k rows through the writer would cost
    the loop seconds of CPU before the quiet window."""
    from backend.messages import ExitStatus, RunState
    from backend.recording.store import RunStart
    from backend.telemetry import NOT_RECORDED, TelemetryMessage

    run_id = store.create_run(RunStart({}, {}, "scenario", [(300.0, 220.0)], []))
    message = TelemetryMessage.model_validate({
        "robot_state": "tracking", "robot": {"x": 101.5, "y": 202.25, "vx": 0.5, "vy": -0.25},
        "mode": "global", "target": (300.0, 220.0), "target_index": 0, "distance": 123.45,
        "command": {"alpha": 1.23456, "beta": 1.5708, "frequency": 35.0, "amplitude": 1.0},
        "stage_ms": {"segment": 3.2, "track": 0.4, "plan": 1.1, "pipeline": 5.0}, "seq": 0,
        "t_capture": 1.7e9, "run_id": run_id, "state": RunState.RUNNING, "stale": False,
        "lost_frames": 0, "fps": 25.0,
    })  # fmt: skip
    data = message.model_dump_json(exclude=set(NOT_RECORDED))
    assert store.sync(60), "the store did not commit the old run's record"
    db = sqlite3.connect(store.path, timeout=30)
    try:
        with db:
            db.executemany(
                "INSERT INTO telemetry (run_id, seq, t_capture, data) VALUES (?, ?, ?, ?)",
                ((run_id, seq, 1.7e9 + seq / 25, data) for seq in range(rows)),
            )
    finally:
        db.close()
    store.end_run(run_id, ExitStatus.SUCCESS, "scenario")
    assert store.sync(60), "the store did not commit the old run's end"
    return run_id


@contextmanager
def watch_zero(svc: Service) -> Iterator[list[float]]:
    """Timestamps (perf_counter) of the coil driver's zero commands issued with the E-stop
    latched, while inside: the first after a press is when the E-stop has taken effect."""
    coils, runner = svc.rig.coils, svc.runner
    original, stamps = coils.zero, []

    def zero() -> None:
        original()
        if runner.status.estop:
            stamps.append(time.perf_counter())

    setattr(coils, "zero", zero)  # noqa: B010 (an instance's method, replaced while inside)
    try:
        yield stamps
    finally:
        setattr(coils, "zero", original)  # noqa: B010


@dataclasses.dataclass(frozen=True)
class Press:
    """One E-stop press over HTTP: the answer, and request → latched zero / answer [ms] (the
    latch is None when no zero came with the E-stop latched)."""

    response: httpx.Response
    latch_ms: float | None
    answer_ms: float


def press_estop(client: httpx.Client, zeroes: list[float], wait_s: float = 0.0) -> Press:
    """Press the E-stop as a viewer; ``zeroes`` are :func:`watch_zero`'s timestamps.  The
    latched zero is looked for when the answer is in, and for ``wait_s`` [s] more (a command
    in flight zeroes the coils after the answer)."""
    pressed = time.perf_counter()
    response = client.post("/api/estop", headers=VIEWER)
    answered = time.perf_counter()
    deadline = answered + wait_s
    while (latched := next((t for t in zeroes if t >= pressed), None)) is None:
        if time.perf_counter() >= deadline:
            break
        time.sleep(0.005)
    latch_ms = None if latched is None else (latched - pressed) * 1e3
    return Press(response, latch_ms, (answered - pressed) * 1e3)


def db_runs(db_path: Path) -> dict[int, dict[str, Any]]:
    """The committed run rows, read from the file by a connection of our own."""
    db = sqlite3.connect(f"file:{db_path}?mode=ro", uri=True)
    db.row_factory = sqlite3.Row
    try:
        return {r["id"]: dict(r) for r in db.execute("SELECT * FROM runs")}
    finally:
        db.close()


def db_seqs(db_path: Path, run_id: int) -> list[int]:
    db = sqlite3.connect(f"file:{db_path}?mode=ro", uri=True)
    try:
        query = "SELECT seq FROM telemetry WHERE run_id=? ORDER BY seq"
        return [seq for (seq,) in db.execute(query, (run_id,))]
    finally:
        db.close()
