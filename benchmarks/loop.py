"""``parkour bench loop``: per-frame loop latency of the service with WebSocket clients.

For each frame size a simulated dense scene at the paper's Fig. 6A obstacle density (50 dynamic
+ 5 static obstacles per 2000² px, so the count scales with the frame area) is served by the
real app (uvicorn on 127.0.0.1, random port) with ``--clients`` WebSocket viewers.  A run
drives the robot toward the scene's goal; we report, per frame, the pipeline time
(perception → plan → escape → command) and the whole cycle (pipeline + coils + store +
hand-off to the encoder), as p50 / p99 [ms], with frames seen per client.
Targets (issue 8): p50 ≤ 10 ms, p99 ≤ 25 ms.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import socket
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

HELP = "per-frame loop latency of the served loop with WebSocket clients connected"
SIZES = ((2448, 2048), (1024, 1024))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seconds", type=float, default=8.0, help="timed run per size [s]")
    parser.add_argument("--clients", type=int, default=4, help="WebSocket viewers")
    parser.add_argument("--pipeline", help="module:callable (default: settings / PARKOUR_PIPELINE)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def run(args: argparse.Namespace) -> int:
    from backend.cli.errors import UsageError
    from backend.rig import load_factory
    from backend.settings import Settings

    if args.seconds <= 0 or not 0 <= args.clients <= 64:
        raise UsageError("need --seconds > 0 and 0 ≤ --clients ≤ 64")
    extra = {"pipeline": args.pipeline} if args.pipeline else {}
    with tempfile.TemporaryDirectory() as tmp:
        settings = Settings(data_dir=Path(tmp), record_video=False, sim_seed=args.seed, **extra)
        try:
            load_factory(settings.pipeline)
        except ValueError as exc:
            raise UsageError(f"{exc}; pass --pipeline module:callable") from exc
        results = [_bench_size(settings, size, args.seconds, args.clients) for size in SIZES]
    if args.json:
        print(json.dumps({"pipeline": settings.pipeline, "results": results}))
    else:
        print(f"pipeline {settings.pipeline}, {args.clients} WebSocket clients")
        for r in results:
            print(
                f"{r['width']}×{r['height']} ({r['obstacles']} obstacles): {r['frames']} frames, "
                f"pipeline p50 "
                f"{r['pipeline_p50_ms']:.2f} / p99 {r['pipeline_p99_ms']:.2f} ms, cycle p50 "
                f"{r['cycle_p50_ms']:.2f} / p99 {r['cycle_p99_ms']:.2f} ms, loop "
                f"{r['fps']:.1f} fps; JPEG {r['encoded']} encoded, {r['encoder_dropped']} "
                f"dropped (latest wins); frames per client {r['client_frames']}; "
                f"run {r['run_exit']}"
            )
    return 0


def _bench_size(
    settings: Any, size: tuple[int, int], seconds: float, clients: int
) -> dict[str, Any]:
    import numpy as np
    import uvicorn

    from backend.rig import build_sim_rig
    from backend.service import create_app
    from hardware.sim.scenes import open_field

    area = size[0] * size[1] / 2000.0**2  # Fig. 6A: 50 + 5 obstacles in 2000² px
    n_dynamic, n_static = round(50 * area), max(1, round(5 * area))
    world = open_field(
        settings.sim_seed, name="dense-fixed-target", size=size, n_dynamic=n_dynamic,
        n_static=n_static,
    ).world  # fmt: skip
    start = [float(v) for v in world.robot.pos]
    goal = [float(v) for v in world.targets[0].pos]
    app = create_app(settings, build_sim_rig(settings, world))
    listener = socket.socket()
    listener.bind(("127.0.0.1", 0))
    server = uvicorn.Server(uvicorn.Config(app, log_level="warning", ws_per_message_deflate=False))
    thread = threading.Thread(target=server.run, kwargs={"sockets": [listener]}, daemon=True)
    thread.start()
    while not server.started:
        time.sleep(0.05)
    address = f"127.0.0.1:{listener.getsockname()[1]}"
    try:
        runner = app.state.service.runner
        encoder = app.state.service.hub.encoder
        enc0, drop0 = encoder.encoded, encoder.dropped
        counts = asyncio.run(_drive(address, start, goal, seconds, clients, runner))
        cycles = np.array(list(runner.cycle_ms)[-counts["frames"] :] or [0.0])
        rows = app.state.service.store.telemetry(counts["run_id"])
        run = app.state.service.store.get_run(counts["run_id"]) or {}
        pipe = np.array([r.stage_ms["pipeline"] for r in rows] or [0.0])
        encoded, dropped = encoder.encoded - enc0, encoder.dropped - drop0
    finally:
        server.should_exit = True
        thread.join(15)
        listener.close()
    return {
        "width": size[0],
        "height": size[1],
        "obstacles": n_dynamic + n_static,
        "frames": int(len(rows)),
        "pipeline_p50_ms": float(np.percentile(pipe, 50)),
        "pipeline_p99_ms": float(np.percentile(pipe, 99)),
        "cycle_p50_ms": float(np.percentile(cycles, 50)),
        "cycle_p99_ms": float(np.percentile(cycles, 99)),
        "fps": _rate(rows, seconds),
        "run_exit": f"{run.get('status')}: {run.get('reason')}",
        "client_frames": counts["client_frames"],
        "encoded": encoded,
        "encoder_dropped": dropped,
    }


def _rate(rows: list[dict[str, Any]], seconds: float) -> float:
    """Processed frames per second while the run lasted (it may end before ``seconds``)."""
    if len(rows) < 2:
        return len(rows) / seconds
    span = float(rows[-1]["t_capture"]) - float(rows[0]["t_capture"])
    return (len(rows) - 1) / span if span > 0 else len(rows) / seconds


async def _drive(
    address: str, start: list[float], goal: list[float], seconds: float, clients: int, runner: Any
) -> dict[str, Any]:
    import httpx
    import websockets

    frames = [0] * clients

    async def viewer(i: int, stop: asyncio.Event) -> None:
        async with websockets.connect(f"ws://{address}/ws", max_size=2**25) as ws:
            while not stop.is_set():
                try:
                    msg = await asyncio.wait_for(ws.recv(), 0.5)
                except TimeoutError:
                    continue
                frames[i] += isinstance(msg, bytes)

    stop = asyncio.Event()
    tasks = [asyncio.create_task(viewer(i, stop)) for i in range(clients)]
    headers = {"X-Client-Id": "bench"}
    async with httpx.AsyncClient(base_url=f"http://{address}", headers=headers) as http:
        (await http.post("/api/lease", json={})).raise_for_status()
        (await http.post("/api/robot", json={"x": start[0], "y": start[1]})).raise_for_status()
        (await http.put("/api/targets", json={"points": [goal]})).raise_for_status()
        runner.cycle_ms.clear()
        r = await http.post("/api/runs", json={})
        r.raise_for_status()
        await asyncio.sleep(seconds)
        await http.post("/api/runs/current/stop")
    stop.set()
    await asyncio.gather(*tasks, return_exceptions=True)
    return {"run_id": r.json()["run_id"], "frames": len(runner.cycle_ms), "client_frames": frames}
