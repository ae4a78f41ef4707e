"""``parkour bench vision``: per-frame perception time (segmentation + tracking).

Renders a synthetic bright-field video (≈60 moving cells, a curved wall, a Janus-bead robot)
at 2448×2048 (FLIR BFS-U3-50S5C) and 2000×2000, runs ``Perceiver.process`` on every frame
and prints the median and 95th percentile [ms] per stage, next to a plain OpenCV
gray + threshold + findContours reference on the same frames.  Rendering is not timed.
"""

from __future__ import annotations

import argparse
import time
from typing import Any

HELP = "time perception (segmentation + tracking) per frame on synthetic video"
SIZES = ((2448, 2048), (2000, 2000))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--frames", type=int, default=120, help="timed frames per size (≥ 1)")
    parser.add_argument("--cells", type=int, default=60, help="moving cells per scene")
    parser.add_argument(
        "--downscale", type=int, default=0, help="mask downscale factor (0 = automatic)"
    )
    parser.add_argument(
        "--threads", type=int, default=-1, help="cv2.setNumThreads (-1 = OpenCV default)"
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def run(args: argparse.Namespace) -> int:
    import json

    from backend.cli.errors import UsageError

    if args.frames < 1 or args.cells < 0 or not 0 <= args.downscale <= 8:
        raise UsageError("need --frames ≥ 1, --cells ≥ 0 and 0 ≤ --downscale ≤ 8")
    if args.threads >= 0:
        import cv2

        cv2.setNumThreads(args.threads)
    import os

    results = [_bench_size(w, h, args) for w, h in SIZES]
    load = os.getloadavg()[0]
    if args.json:
        print(json.dumps({"load_average_1min": load, "sizes": results}))
        return 0
    print(f"load average (1 min) {load:.2f} on {os.cpu_count()} CPUs")
    for r in results:
        print(
            f"{r['width']}x{r['height']}: {r['frames']} frames, {r['obstacles']} obstacles, "
            f"robot {r['robot']}, downscale {r['downscale']}"
        )
        print(
            f"  perception total  median {r['median_ms']:.2f} ms  p95 {r['p95_ms']:.2f} ms  "
            f"min {r['min_ms']:.2f} ms  (sum of stage medians {r['stage_sum_ms']:.2f} ms)"
        )
        stages = "  ".join(f"{k} {v:.2f}" for k, v in r["stages_median_ms"].items())
        print(f"  stages (median ms): {stages}")
        print(f"  reference gray+threshold+findContours median {r['reference_ms']:.2f} ms")
    return 0


def _bench_size(width: int, height: int, args: argparse.Namespace) -> dict[str, Any]:
    import cv2
    import numpy as np

    from backend.vision.config import PerceptionConfig, RobotConfig, SegmentConfig
    from backend.vision.perceive import Perceiver
    from backend.vision.synthetic import Renderer, random_scene
    from hardware.protocols import Frame

    scene = random_scene(width, height, args.cells, seed=args.seed, speed=2.0)
    renderer = Renderer(scene)
    config = PerceptionConfig(
        segment=SegmentConfig(downscale=args.downscale),
        robot=RobotConfig(dark_threshold=70),
    )
    perceiver = Perceiver(config)
    image, truth = renderer.frame(0)
    assert truth.robot is not None
    perceiver.select_robot(truth.robot)
    perceiver.process(Frame(image, 0.0, 0))
    totals: list[float] = []
    stages: dict[str, list[float]] = {}
    reference: list[float] = []
    n_obs = 0
    for t in range(1, args.frames + 1):
        image, _ = renderer.frame(t)
        out = perceiver.process(Frame(image, float(t), t))
        totals.append(out.timings["total"])
        for k, v in out.timings.items():
            stages.setdefault(k, []).append(v)
        n_obs = len(out.obstacles)
        t0 = time.perf_counter()
        gray = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        _, mask = cv2.threshold(gray, 145, 255, cv2.THRESH_BINARY_INV)
        cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        reference.append((time.perf_counter() - t0) * 1e3)
    return {
        "width": width,
        "height": height,
        "frames": args.frames,
        "downscale": config.segment.scale_for((height, width)),
        "obstacles": n_obs,
        "robot": str(out.robot.state),
        "median_ms": float(np.median(totals)),
        "p95_ms": float(np.percentile(totals, 95)),
        "min_ms": float(np.min(totals)),
        "stage_sum_ms": float(sum(np.median(v) for k, v in stages.items() if k != "total")),
        "stages_median_ms": {k: float(np.median(v)) for k, v in stages.items()},
        "reference_ms": float(np.median(reference)),
    }
