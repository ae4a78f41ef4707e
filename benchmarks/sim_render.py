"""``parkour bench sim-render``: simulated microscope render time and world step time.

Renders the Fig. 6A dense field (55 obstacles) at 1024×1024 (2000² world px at scale 0.512)
and at 2448×2048 (FLIR BFS-U3-50S5C, world of the same size at scale 1), plus the vascular
phantom scene at 1200×800, and prints median / p95 render [ms/frame]; then times
``World.step`` [ms] for the dense field (robot rolling) and the phantom (advected cells);
then one ``step_disks`` frame [µs] of the RL arena (2000² px, 50 moving + 5 static disks,
radii 25–50 px, 4–8 px/frame) and of a 200-disk arena, and one ``EscapeEnv`` episode
(reset + random actions until it ends) [ms].
"""

from __future__ import annotations

import argparse
import time
from typing import Any

HELP = "time the simulated microscope renderer and the world step"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--frames", type=int, default=100, help="timed frames per case (≥ 1)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def run(args: argparse.Namespace) -> int:
    import json

    from backend.cli.errors import UsageError

    if args.frames < 1:
        raise UsageError("need --frames ≥ 1")
    result: dict[str, Any] = {
        "render": _render_cases(args),
        "step": _step_cases(args),
        "disks": _disk_cases(args),
        "env": _env_case(args),
    }
    if args.json:
        print(json.dumps(result))
        return 0
    for r in result["render"]:
        print(
            f"render {r['case']:<22} {r['width']}x{r['height']}: "
            f"p50 {r['p50_ms']:.2f} ms, p95 {r['p95_ms']:.2f} ms/frame"
        )
    for r in result["step"]:
        print(f"step   {r['case']:<22} p50 {r['p50_ms']:.3f} ms, p95 {r['p95_ms']:.3f} ms")
    for r in result["disks"]:
        print(
            f"disks  {r['case']:<22} p50 {r['p50_ms'] * 1e3:.1f} µs, "
            f"mean {r['mean_ms'] * 1e3:.1f} µs per step_disks frame"
        )
    e = result["env"]
    print(f"env    {e['case']:<22} mean {e['mean_ms']:.2f} ms per episode ({e['steps']:.1f} steps)")
    return 0


def _scenes(seed: int) -> list[tuple[str, Any, float]]:
    from hardware.sim.scenes import dense_field, vascular_phantom

    return [
        ("dense-field", dense_field(seed), 0.512),
        ("dense-field-flir", dense_field(seed, size=(2448, 2048)), 1.0),
        ("vascular-phantom", vascular_phantom(seed), 1.0),
    ]


def _drive(scene: Any) -> None:
    import math

    from hardware.protocols import FieldCommand

    cmd = FieldCommand.roll_toward(math.pi / 4, scene.frequencies_hz[0], scene.amplitude_mt)
    scene.world.apply(cmd)


def _render_cases(args: argparse.Namespace) -> list[dict[str, Any]]:
    from hardware.sim.render import RenderConfig, Renderer

    out = []
    for name, scene, scale in _scenes(args.seed):
        _drive(scene)
        renderer = Renderer.for_world(scene.world, RenderConfig(scale=scale, seed=args.seed))
        snaps = [scene.world.step() for _ in range(args.frames)]
        renderer.render(snaps[0])  # warm-up
        times = []
        for snap in snaps:
            t0 = time.perf_counter()
            renderer.render(snap)
            times.append((time.perf_counter() - t0) * 1e3)
        w, h = renderer.size
        out.append({"case": name, "width": w, "height": h, **_stats(times)})
    return out


def _step_cases(args: argparse.Namespace) -> list[dict[str, Any]]:
    out = []
    for name, scene, _ in _scenes(args.seed):
        if name.endswith("flir"):
            continue
        _drive(scene)
        times = []
        for _ in range(args.frames):
            t0 = time.perf_counter()
            scene.world.step()
            times.append((time.perf_counter() - t0) * 1e3)
        out.append({"case": name, **_stats(times)})
    return out


def _disk_cases(args: argparse.Namespace) -> list[dict[str, Any]]:
    import numpy as np

    from hardware.sim.disks import random_disks, step_disks

    bounds = (2000.0, 2000.0)
    out = []
    for name, n_dynamic, n_static in (("rl-arena-55", 50, 5), ("arena-200", 190, 10)):
        rng = np.random.default_rng(args.seed)
        disks = random_disks(rng, n_dynamic, n_static, (25.0, 50.0), (4.0, 8.0), bounds)
        times = []
        for _ in range(10 * args.frames):
            t0 = time.perf_counter()
            step_disks(disks, bounds)
            times.append((time.perf_counter() - t0) * 1e3)
        out.append({"case": name, "mean_ms": float(np.mean(times)), **_stats(times)})
    return out


def _env_case(args: argparse.Namespace) -> dict[str, Any]:
    import numpy as np

    from models.escape_env import EscapeEnv

    env, rng = EscapeEnv(), np.random.default_rng(args.seed)
    episodes, steps = max(5, args.frames // 2), 0
    t0 = time.perf_counter()
    for k in range(episodes):
        env.reset(seed=args.seed + k)
        done = False
        while not done:
            _, _, terminated, truncated, _ = env.step(int(rng.integers(9)))
            steps, done = steps + 1, terminated or truncated
    mean_ms = (time.perf_counter() - t0) * 1e3 / episodes
    return {"case": "escape-episode", "mean_ms": mean_ms, "steps": steps / episodes}


def _stats(times: list[float]) -> dict[str, float]:
    import numpy as np

    return {
        "p50_ms": float(np.percentile(times, 50)),
        "p95_ms": float(np.percentile(times, 95)),
        "frames": len(times),
    }
