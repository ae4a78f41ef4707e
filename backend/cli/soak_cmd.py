"""``parkour soak [--frames 90000]``: a long accelerated trial with repeated transits.

Runs the real :class:`backend.loop.runner.Runner` on a lock-stepped simulated camera (every frame is
rendered, processed and recorded; no wall-clock pacing), in *loop targets* mode between the
scene's start and goal, with the JPEG encoder and (optionally) video recording on.  Prints
the RSS growth after warm-up [MB] and the telemetry rows lost (frames processed in the run
minus rows stored); the targets are RSS growth < 50 MB and zero lost rows.  90 000 frames
are one hour at 25 fps.
"""

from __future__ import annotations

import argparse
from typing import Any

from backend.cli.errors import UsageError
from backend.messages import Event, EventKind
from backend.telemetry import TelemetryMessage


def register(sub: Any) -> None:
    p = sub.add_parser("soak", help="accelerated long trial: RSS growth and lost telemetry rows")
    p.add_argument("--frames", type=int, default=90_000, help="frames in the run (25 fps = 1 h)")
    p.add_argument("--size", type=int, default=1024, help="square frame side [px]")
    p.add_argument("--warmup", type=int, default=500, help="frames before the RSS baseline")
    p.add_argument("--pipeline", help="module:callable (default: settings / PARKOUR_PIPELINE)")
    p.add_argument("--video", action="store_true", help="also record video segments")
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(func=run)


def _rss_mb() -> float:
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return float("nan")


class _Counter:
    """Observer: counts frames processed during the run and feeds the JPEG encoder."""

    def __init__(self, encoder: Any) -> None:
        self.encoder = encoder
        self.run_frames = 0
        self.recorder: Any = None

    def on_frame(self, annotated: Any, frame: Any, message: TelemetryMessage) -> None:
        self.run_frames += message.run_id is not None
        self.encoder.submit(annotated, frame.seq, message.t_capture)

    def on_event(self, event: Event) -> None:
        return None

    def on_state(self, status: Any) -> None:
        return None

    def on_run(self, run_id: int | None) -> None:
        return None


def run(args: argparse.Namespace) -> int:
    if args.frames < 1 or args.size < 256 or args.warmup < 0:
        raise UsageError("need --frames ≥ 1, --size ≥ 256 and --warmup ≥ 0")
    import tempfile
    import time
    from dataclasses import replace
    from pathlib import Path

    from backend.loop.runner import Runner, RunnerConfig
    from backend.recording.store import Store
    from backend.rig import load_factory
    from backend.service.broadcast import FrameEncoder
    from backend.settings import Settings

    extra = {"pipeline": args.pipeline} if args.pipeline else {}
    with tempfile.TemporaryDirectory() as tmp:
        settings = Settings(data_dir=Path(tmp), record_video=args.video, **extra)
        try:
            load_factory(settings.pipeline)
        except ValueError as exc:
            raise UsageError(f"{exc}; pass --pipeline module:callable") from exc
        rig, start, goal = _lockstep_rig(settings, args.size, args.seed)
        store = Store(settings.db_path, settings.telemetry_batch_rows, settings.telemetry_flush_s)
        observer = _Counter(FrameEncoder(lambda f: None, settings.stream_max_width))
        config = RunnerConfig(lost_robot_frames=10**6, monotonic_clock=False, rig=rig.info)
        runner = Runner(rig.camera, rig.coils, rig.build_pipeline(), store, config, observer)
        runner.start()
        runner.select_robot(*start).result(30)
        runner.set_targets([goal, start]).result(30)
        runner.set_params(replace(runner.status.params, loop_targets=True)).result(30)
        run_id = runner.start_run("soak").result(30)
        t0, rss0 = time.monotonic(), None
        while observer.run_frames < args.frames and runner.status.run_id == run_id:
            if rss0 is None and observer.run_frames >= args.warmup:
                rss0 = _rss_mb()
            time.sleep(0.05)
        runner.stop_run("soak complete").result(30)
        elapsed = time.monotonic() - t0
        rss1 = _rss_mb()
        runner.close()
        observer.encoder.close()
        rig.close()
        run = store.get_run(run_id) or {}
        rows = store.count_telemetry(run_id)
        arrivals = sum(e.kind is EventKind.TARGET_REACHED for e in store.events(run_id, 10**7))
        store.close()
    lost = observer.run_frames - rows
    growth = rss1 - (rss0 if rss0 is not None else rss1)
    print(f"pipeline {settings.pipeline}: {observer.run_frames} frames in {elapsed:.1f} s "
          f"({observer.run_frames / elapsed:.0f} fps), {arrivals} arrivals, run "
          f"{run.get('status')}: {run.get('reason')}")  # fmt: skip
    print(f"RSS {rss0 or rss1:.1f} → {rss1:.1f} MB (growth {growth:+.1f} MB); telemetry rows "
          f"{rows}, lost {lost}")  # fmt: skip
    return 0 if lost == 0 and growth < 50 else 1


def _lockstep_rig(settings: Any, size: int, seed: int) -> tuple[Any, Any, Any]:
    from backend.rig import Rig, load_factory
    from hardware.sim.camera import SimCamera
    from hardware.sim.coils import SimCoils
    from hardware.sim.render import Renderer
    from hardware.sim.scenes import open_field

    area = (size / 1024) ** 2  # 20 moving + 3 static cells per 1024² px
    world = open_field(
        seed, size=(size, size), n_dynamic=max(1, round(20 * area)), n_static=round(3 * area)
    ).world
    start = tuple(float(v) for v in world.robot.pos)
    goal = tuple(float(v) for v in world.targets[0].pos)
    rig = Rig(
        name="sim-lockstep", camera=SimCamera(world, Renderer.for_world(world), mode="lockstep"),
        coils=SimCoils(world), frame_size=world.size, um_per_px=world.robot.scale.um_per_px,
        fps=1.0 / world.dt, pipeline_factory=load_factory(settings.pipeline), settings=settings,
        world=world, monotonic_clock=False, info={"rig": "sim-lockstep", "size": size},
    )  # fmt: skip
    return rig, start, goal
