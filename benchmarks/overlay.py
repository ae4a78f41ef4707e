"""``parkour bench overlay``: what the client overlay's telemetry costs the control thread.

Since the stream carries the raw frame, each frame's telemetry carries the plan path (simplified
to 0.5 px, :func:`backend.loop.frame_telemetry.plan_path`) and, while escaping, the zone that
triggered it (:func:`~backend.loop.frame_telemetry.escape_zone`); both are built on the control
thread.  On the dense sim scene (robot at its start, the target at the far corner, the product
perception and navigator), this times per frame: ``plan_path``, ``escape_zone`` (a Case I
decision whose arrow tip lies in the nearest zone), validating a ``FrameTelemetry`` with and
without the path, and serialising it (the broadcaster's ``model_dump_json``), as p50 / p99 /
max [µs]; and prints the path's vertices before and after simplification and the message size.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from typing import Any

HELP = "time the overlay telemetry (plan path, escape zone) per frame on the control thread"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--frames", type=int, default=300, help="timed frames (≥ 50)")


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from backend.cli.errors import UsageError
    from backend.loop.frame_telemetry import escape_zone, plan_path
    from backend.loop.pipeline import VisionPipeline, observation
    from backend.telemetry import FrameTelemetry
    from backend.vision.config import PerceptionConfig, RobotConfig
    from hardware.protocols import Frame
    from hardware.sim.render import Renderer
    from hardware.sim.scenes import dense_field
    from planners.escape.types import EscapeCase
    from planners.navigation.types import Mode, NavDecision

    n = args.frames
    if n < 50:
        raise UsageError("need --frames ≥ 50")
    scene = dense_field(0)
    snap = scene.world.snapshot()
    image = Renderer.for_world(scene.world).render(snap)
    pipe = VisionPipeline(perception=PerceptionConfig(robot=RobotConfig(radius=25.0)))
    pipe.process(Frame(image, 0.0, 0), active=False)
    pipe.select_robot(float(snap.robot_pos[0]), float(snap.robot_pos[1]))
    pipe.set_targets([(1800.0, 1800.0)])
    perc = pipe.perceiver.process(Frame(image, 0.04, 1))
    obs = observation(perc, 10.0)
    if obs is None:
        raise UsageError("the robot was not tracked on the dense scene")
    decision = pipe.navigator.step(obs)
    plan = decision.plan
    if plan is None or not plan.ok:
        raise UsageError(f"no plan on the dense scene ({decision.mode})")
    m = np.asarray(perc.robot.position)
    ob = min(perc.obstacles, key=lambda o: float(np.hypot(*(np.asarray(o.center) - m))))
    tip = np.asarray(ob.center)  # Case I aims at a' = 2m − a
    escape = NavDecision(Mode.ESCAPE, 0.0, 2 * m - tip, decision.target, 0, plan, EscapeCase.CASE_I)
    path = plan_path(decision)
    with_path = FrameTelemetry(path=path, escape_zone=escape_zone(perc, escape))
    print(
        f"dense scene: {len(perc.obstacles)} obstacles; plan {len(plan.waypoints)} vertices, "
        f"drawn {len(path)}; message {len(with_path.model_dump_json())} B with path and zone, "
        f"{len(FrameTelemetry().model_dump_json())} B without"
    )
    _report("plan_path", _times(n, plan_path, decision))
    _report("escape_zone (Case I)", _times(n, escape_zone, perc, escape))
    _report("FrameTelemetry + path", _times(n, lambda: FrameTelemetry(path=path)))
    _report("FrameTelemetry", _times(n, FrameTelemetry))
    _report("dump_json + path", _times(n, with_path.model_dump_json))
    return 0


def _times(n: int, fn: Callable[..., Any], *args: Any) -> list[float]:
    out = []
    for _ in range(n):
        t0 = time.perf_counter_ns()
        fn(*args)
        out.append((time.perf_counter_ns() - t0) / 1e3)
    return out


def _report(name: str, us: list[float]) -> None:
    import numpy as np

    p50, p99 = np.percentile(us, [50, 99])
    print(f"{name:>24}: p50 {p50:7.1f} µs  p99 {p99:7.1f} µs  max {max(us):7.1f} µs")
