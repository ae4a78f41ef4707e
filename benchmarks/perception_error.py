"""``parkour bench perception-error``: why pipeline mode collides more than oracle mode
(issue #14 item 2), and what each perception fix buys.

For each controller (``--controllers``) and each set of perception fixes (``--fixes``, see
:class:`backend.scenarios.types.PerceptionFixes`), ``--seeds`` runs of ``--scenario`` (default
the dense arena, Fig. 6A) in pipeline mode (rendered frames → segmentation → tracking →
navigator), from ``--seed`` on (held out: ≥ 1000); with ``--oracle`` the same seeds in oracle
mode beside them.  The variants of one seed run one after the other, so a change of machine
load touches them alike.

Printed per variant: arrival and collision-free arrival [%] with a 95 % Wilson interval, the
perception's errors against the truth (:mod:`backend.scenarios.perception_error`: centre
error [px], velocity error [px/frame] steady and in the 15 frames after a bounce, the latency
of the velocity estimate [frames], moving obstacles reported at rest [%], the safety radius of
a disk of r ≤ 30 px against the oracle's r + R + δ [px], the robot's error [px], missed and false
detections per frame), then every collision with its cause.  ``--log`` appends one JSON line per
run as it finishes, so a long run that is stopped keeps what it measured.
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import os
import sys
from dataclasses import asdict
from pathlib import Path
from typing import Any

HELP = "perception error against the truth and the cause of each collision, pipeline mode"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", default="dense-fixed-target", help="scenario (Fig. 6A)")
    parser.add_argument("--seeds", type=int, default=20, help="runs per variant (≥ 1)")
    parser.add_argument("--seed", type=int, default=1000, help="first seed (held out)")
    parser.add_argument(
        "--controllers", nargs="+", default=["rule"], choices=("none", "rule", "rl")
    )
    parser.add_argument(
        "--fixes",
        nargs="+",
        default=["all"],
        metavar="FIXES",
        help="perception fixes per variant: none, all, or a comma list of manoeuvre, buffer",
    )
    parser.add_argument("--oracle", action="store_true", help="also oracle mode, same seeds")
    parser.add_argument("--max-frames", type=int, default=None, help="frame budget per run")
    parser.add_argument("--log", type=Path, default=None, help="append one JSON line per run")
    parser.add_argument("--json", action="store_true", help="print one JSON object at the end")


def run(args: argparse.Namespace) -> int:
    from backend.cli.errors import UsageError
    from backend.loop.contract import Controller
    from backend.loop.controllers import ControllerUnavailable
    from backend.scenarios.episode import RunResult, run_scenario
    from backend.scenarios.registry import get_scenario
    from backend.scenarios.types import PerceptionFixes, RunConfig

    if args.seeds < 1 or args.seed < 0 or (args.max_frames is not None and args.max_frames < 1):
        raise UsageError("need --seeds ≥ 1, --seed ≥ 0 and --max-frames ≥ 1")
    try:
        spec = get_scenario(args.scenario)
        fixes = [PerceptionFixes.parse(f) for f in args.fixes]
    except (KeyError, ValueError) as exc:
        raise UsageError(str(exc.args[0])) from exc
    variants: list[tuple[str, RunConfig]] = []
    for ctrl in args.controllers:
        for fx in fixes:
            cfg = RunConfig(Controller(ctrl), mode="pipeline", max_frames=args.max_frames,
                            fixes=fx)  # fmt: skip
            variants.append((f"{ctrl} pipeline fixes={fx.describe()}", cfg))
        if args.oracle:
            oracle = RunConfig(Controller(ctrl), max_frames=args.max_frames)
            variants.append((f"{ctrl} oracle", oracle))
    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    when = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")
    seeds = range(args.seed, args.seed + args.seeds)
    results: dict[str, list[RunResult]] = {name: [] for name, _ in variants}
    try:
        for seed in seeds:
            for name, cfg in variants:
                r = run_scenario(spec, seed, cfg)
                results[name].append(r)
                _log(args.log, name, r)
                hits = r.collisions + r.wall_collisions
                print(f"{name} seed {seed}: reached {r.reached}, collisions {hits}",
                      file=sys.stderr, flush=True)  # fmt: skip
    except ControllerUnavailable as exc:
        raise UsageError(str(exc)) from exc
    report = {
        "command": _command(args),
        "date": when,
        "load_average": load,
        "variants": [_variant(name, results[name]) for name, _ in variants],
    }
    if args.json:
        print(json.dumps(report))
    else:
        _print(report)
    return 0


def _log(path: Path | None, name: str, r: Any) -> None:
    if path is None:
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("a") as fh:
        fh.write(json.dumps({"variant": name, **r.to_json()}) + "\n")


def _command(args: argparse.Namespace) -> str:
    parts = [
        "parkour bench perception-error",
        f"--scenario {args.scenario}",
        f"--seeds {args.seeds}",
        f"--seed {args.seed}",
        "--controllers " + " ".join(args.controllers),
        "--fixes " + " ".join(args.fixes),
    ]
    if args.oracle:
        parts.append("--oracle")
    if args.max_frames is not None:
        parts.append(f"--max-frames {args.max_frames}")
    return " ".join(parts)


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95 % Wilson score interval of k successes in n trials (rates in 0..1)."""
    if n == 0:
        return (0.0, 1.0)
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (max(0.0, centre - half), min(1.0, centre + half))


def _variant(name: str, results: list[Any]) -> dict[str, Any]:
    from backend.scenarios.detection import DetectionTally
    from backend.scenarios.perception_error import PerceptionErrorTally

    n = len(results)
    arrived = sum(r.reached for r in results)
    free = sum(r.reached and r.collision_free for r in results)
    out: dict[str, Any] = {
        "variant": name,
        "runs": n,
        "arrival_rate": arrived / n,
        "collision_free_arrival_rate": free / n,
        "collision_free_ci95": wilson(free, n),
        "collisions": sum(r.collisions + r.wall_collisions for r in results),
        "colliding_seeds": [r.seed for r in results if not r.collision_free],
    }
    det = DetectionTally.pooled(r.detection for r in results)
    if det.frames:
        out["missed_per_frame"] = (det.cells - det.recalled) / det.frames
        out["false_per_frame"] = (det.detections - det.true_detections) / det.frames
        out["perception"] = asdict(
            PerceptionErrorTally.pooled([r.perception for r in results]).summary()
        )
    return out


def _print(report: dict[str, Any]) -> None:
    print(f"# `{report['command']}`: {report['date']}, load average {report['load_average']}")
    print(
        "| variant | runs | arrival % | collision-free % (95 % CI) | centre err p50 / p95 px "
        "| vel. err steady / after bounce p95 px/frame | vel. lag frames | settle p50 / p95 "
        "| at rest % | safety − oracle (r ≤ 30) p50 px | robot err p95 px "
        "| missed / false per frame |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for v in report["variants"]:
        lo, hi = v["collision_free_ci95"]
        rate = 100 * v["collision_free_arrival_rate"]
        head = (f"| {v['variant']} | {v['runs']} | {100 * v['arrival_rate']:.0f} "
                f"| {rate:.0f} ({100 * lo:.0f}–{100 * hi:.0f}) ")  # fmt: skip
        p = v.get("perception")
        if p is None:
            print(head + "| – " * 8 + "|")
            continue
        print(
            head + f"| {_f(p['position_error']['p50'])} / {_f(p['position_error']['p95'])} "
            f"| {_f(p['velocity_error_steady']['p95'])} / "
            f"{_f(p['velocity_error_after_change']['p95'])} "
            f"| {p['velocity_lag']} | {_f(p['settle']['p50'])} / {_f(p['settle']['p95'])} "
            f"| {100 * p['reported_static_rate']:.1f} | {_f(p['safety_error_small']['p50'])} "
            f"| {_f(p['robot_error']['p95'])} "
            f"| {v['missed_per_frame']:.2f} / {v['false_per_frame']:.2f} |"
        )
    print()
    print("| variant | seed | frame | cause | detected | mode | held | vetoed | track age "
          "| centre err px | vel. err px/frame | speed | at rest | since bounce "
          "| warned est / true frames |")  # fmt: skip
    print("|---|---:|---:|---|---|---|---|---|---:|---:|---:|---:|---|---:|---:|")
    for v in report["variants"]:
        for c in (v.get("perception") or {}).get("collisions", []):
            print(
                f"| {v['variant']} | {c['seed']} | {c['frame']} | {c['cause']} "
                f"| {c['detected']} | {c['mode']} | {c['held']} | {c['vetoed']} "
                f"| {_f(c['track_age'])} | {_f(c['position_error'])} "
                f"| {_f(c['velocity_error'])} | {_f(c['true_speed'])} | {c['reported_static']} "
                f"| {_f(c['since_change'])} | {_f(c['warned_est'])} / {_f(c['warned_true'])} |"
            )


def _f(x: float | None) -> str:
    if x is None:
        return "–"
    return f"{x:.0f}" if float(x).is_integer() else f"{x:.2f}"
