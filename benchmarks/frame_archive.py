"""``parkour bench frame-archive``: per-frame cost of the run frame archive.

Times ``submit`` (the encoder thread's hand-off) and ``write`` (the archive thread) for a
1024 px stream JPEG of the dense sim scene, and the default 2 s fsync spread over its frames,
as p50 / p99 / mean [µs].
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

HELP = "time the run frame archive (hand-off, write, fsync) per frame"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--frames", type=int, default=2000, help="timed frames (≥ 100)")


def run(args: argparse.Namespace) -> int:
    import tempfile

    import numpy as np

    from backend.cli.errors import UsageError
    from backend.recording.frame_archive import FrameArchiveWriter
    from backend.service.broadcast import downscale, encode_jpeg
    from hardware.sim.render import Renderer
    from hardware.sim.scenes import dense_field

    n = args.frames
    if n < 100:
        raise UsageError("need --frames ≥ 100")
    world = dense_field(0).world
    image = Renderer.for_world(world).render(world.snapshot())
    if image.ndim == 2:
        image = np.repeat(image[:, :, None], 3, axis=2)
    jpeg = encode_jpeg(downscale(image, 1024), 80)
    print(f"{n} frames of a {len(jpeg) / 1e3:.0f} kB JPEG")
    with tempfile.TemporaryDirectory() as tmp:
        w = FrameArchiveWriter(Path(tmp) / "write", fsync_s=0)
        _report("write", [_timed(w.write, i, float(i), jpeg, 1024, 1024) for i in range(n)])
        syncs = []
        for k in range(10):  # fsync of 2 s of frames at 25 fps, i.e. the default period
            for i in range(50):
                w.write(n + 50 * k + i, 0.0, jpeg, 1024, 1024)
            syncs.append(_timed(w.sync) / 50)
        _report("fsync per frame (2 s)", syncs)
        w.close()
        w = FrameArchiveWriter(Path(tmp) / "submit", queue_size=n + 1, fsync_s=0)
        _report("submit", [_timed(w.submit, i, float(i), jpeg, 1024, 1024) for i in range(n)])
        w.close()
    return 0


def _timed(fn: Any, *args: Any) -> float:
    t0 = time.perf_counter_ns()
    fn(*args)
    return (time.perf_counter_ns() - t0) / 1e3


def _report(name: str, us: list[float]) -> None:
    import numpy as np

    p50, p99 = np.percentile(us, [50, 99])
    print(f"{name:>24}: p50 {p50:6.1f} µs  p99 {p99:6.1f} µs  mean {np.mean(us):6.1f} µs")
