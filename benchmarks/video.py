"""``parkour bench video``: what each run-video codec costs the recorder thread, per frame.

The frames are the dense sim scene's (the robot rolling across it), downscaled to the stream's
width as the encoder hands them to a run's recorder.  Each codec of
:data:`backend.recording.video.CODECS` writes the same frames in the same run, interleaved in
blocks so that drift hits all alike; the figures are the time per frame [ms] (p50 / p99 /
max), its ratio to mp4v, the bytes per frame, and what an hour at 25 fps comes to [GB].  A
codec must keep up with the camera (p99 well under 40 ms at 25 fps) on the recorder's one
thread.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

HELP = "time each run-video codec per frame (the recorder thread's cost) and its file size"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--frames", type=int, default=150, help="frames per codec (≥ 30)")
    parser.add_argument("--width", type=int, default=1024, help="frame width [px] (stream's)")


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from backend.cli.errors import UsageError
    from backend.recording.video import CODECS, open_writer
    from backend.service.broadcast import downscale
    from hardware.protocols import FieldCommand
    from hardware.sim.render import Renderer
    from hardware.sim.scenes import dense_field

    if args.frames < 30:
        raise UsageError("need --frames ≥ 30")
    scene = dense_field(0)
    world, renderer = scene.world, Renderer.for_world(scene.world)
    world.apply(FieldCommand.roll_toward(0.8, 35.0, 2.0))
    frames = [downscale(renderer.render(world.step()), args.width) for _ in range(args.frames)]
    times: dict[str, list[float]] = {c: [] for c in CODECS}
    sizes: dict[str, int] = {}
    height, width = frames[0].shape[:2]
    with tempfile.TemporaryDirectory() as tmp:
        paths = {c: Path(tmp) / f"{c}{CODECS[c][1]}" for c in CODECS}
        writers = {c: open_writer(c, paths[c], 25.0, width, height) for c in CODECS}
        for start in range(0, len(frames), 10):  # blocks of 10, codecs interleaved
            for codec, writer in writers.items():
                for image in frames[start : start + 10]:
                    t0 = time.perf_counter()
                    writer.write(np.ascontiguousarray(image))
                    times[codec].append((time.perf_counter() - t0) * 1e3)
        for codec, writer in writers.items():
            t0 = time.perf_counter()
            writer.release()  # an H.264 encoder holds frames back: flushing them counts
            times[codec][-1] += (time.perf_counter() - t0) * 1e3
            sizes[codec] = paths[codec].stat().st_size
    print(f"{len(frames)} dense-scene frames of {width}×{height} px per codec, interleaved")
    base = float(np.percentile(times["mp4v"], 50))
    print("codec  p50 [ms]  p99 [ms]  max [ms]  p50 / mp4v  bytes/frame  GB per hour at 25 fps")
    for codec, t in times.items():
        p50, p99, top = (float(np.percentile(t, q)) for q in (50, 99, 100))
        per_frame = sizes[codec] / len(frames)
        print(f"{codec:5}  {p50:8.2f}  {p99:8.2f}  {top:8.2f}  {p50 / base:10.2f}  "
              f"{per_frame:11.0f}  {per_frame * 25 * 3600 / 1e9:8.2f}")  # fmt: skip
    return 0
