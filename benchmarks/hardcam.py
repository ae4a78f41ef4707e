"""``parkour bench hardcam``: the hard-camera suite (issue #14 item 3), each perturbation's
effect on detection and on the closed loop.

For the clean camera and for each perturbation of :mod:`hardware.sim.perturb` at the strength in
:data:`ROWS` (chosen before any measurement, never tuned), ``--seeds`` runs of the dense arena
(Fig. 6A, ``dense-fixed-target``) in pipeline mode (rendered frames → segmentation → tracking
→ navigator, AGP + rule), from ``--seed`` on (held out: the other figures use seeds from 0).
The robot against a vessel wall is a scene, so it runs on ``wall-contact`` beside its own
clean baseline, ``straight-phantom``.

Printed per row: detection (robot found within R of the truth [%], its position error p50 /
p95 [px], cell recall and precision [%]; :mod:`backend.scenarios.detection`) and the closed
loop (arrival and collision-free arrival [%], the pipeline's per-frame time, perception →
command, p50 / p99 / max [ms], wall clock).  Rows print as they finish, then the Markdown table.
"""

from __future__ import annotations

import argparse
import datetime
import os
from dataclasses import dataclass
from typing import Any

HELP = "hard-camera suite: each camera perturbation's effect on detection and the closed loop"


@dataclass(frozen=True, slots=True)
class Row:
    """One line of the table: a name, the scenario, the ``--perturb`` text, the segmentation's
    flat-field feature size [px] (``--flat-field``; 0 = off, the default) and its threshold
    method (``--threshold``; "" = the default, Otsu)."""

    name: str
    scenario: str
    perturb: str = ""
    flat_field_px: float = 0.0
    threshold: str = ""


DENSE, WALL_BASE = "dense-fixed-target", "straight-phantom"
#: [px] the flat field's feature size: twice the dense arena's largest cell (r ≤ 50 px)
FLAT_FIELD_PX = 200.0
ROWS = (
    Row("clean", DENSE),
    Row("defocus", DENSE, "defocus=3"),
    Row("illumination", DENSE, "drift=0.3,vignette=0.5"),
    Row("illumination, flat field", DENSE, "drift=0.3,vignette=0.5", FLAT_FIELD_PX),
    Row("noise", DENSE, "noise=12"),
    Row("dropped frames", DENSE, "drop=0.1"),
    Row("latency", DENSE, "latency=2"),
    Row("out of focus", DENSE, "out-of-focus=0.3"),
    Row("out of focus, adaptive", DENSE, "out-of-focus=0.3", threshold="adaptive"),
    Row("touching", DENSE, "touching=10"),
    Row("red blood cells", DENSE, "rbc=1"),
    Row("wall: clean", WALL_BASE),
    Row("robot against wall", "wall-contact"),
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from backend.batch.options import add_executor_arguments

    names = ", ".join(r.name for r in ROWS)
    parser.add_argument("--seeds", type=int, default=20, help="runs per row (≥ 1)")
    parser.add_argument("--seed", type=int, default=1000, help="first seed (held out)")
    parser.add_argument("--rows", nargs="+", metavar="NAME", help=f"only these rows: {names}")
    parser.add_argument("--max-frames", type=int, default=None, help="frame budget per run")
    parser.add_argument("--json", action="store_true", help="print one JSON object at the end")
    add_executor_arguments(parser, default_workers=1)


def run(args: argparse.Namespace) -> int:
    import json

    from backend.cli.errors import UsageError

    if args.seeds < 1 or args.seed < 0 or (args.max_frames is not None and args.max_frames < 1):
        raise UsageError("need --seeds ≥ 1, --seed ≥ 0 and --max-frames ≥ 1")
    rows = _select(args.rows)
    command = _command(args)
    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    when = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")
    if not args.json:
        print(f"# `{command}`: {when}, load average {load}, "
              f"{os.cpu_count()} CPUs, seeds {args.seed}–{args.seed + args.seeds - 1}")  # fmt: skip
        print(HEADER, flush=True)
    results = []
    for row in rows:
        result = _measure(row, args)
        results.append(result)
        if not args.json:
            print(_line(result), flush=True)
    if args.json:
        print(json.dumps({"date": when, "load_average": load, "rows": results}))
    return 0


def _command(args: argparse.Namespace) -> str:
    """The command line that reproduces this run."""
    parts = ["parkour bench hardcam", f"--seeds {args.seeds}", f"--seed {args.seed}"]
    if args.rows:
        parts.append("--rows " + " ".join(f"'{n}'" for n in args.rows))
    if args.max_frames is not None:
        parts.append(f"--max-frames {args.max_frames}")
    return " ".join([*parts, f"--workers {args.workers}"])


def _select(names: list[str] | None) -> tuple[Row, ...]:
    from backend.cli.errors import UsageError

    if not names:
        return ROWS
    known = {r.name: r for r in ROWS}
    unknown = [n for n in names if n not in known]
    if unknown:
        raise UsageError(f"unknown row {unknown[0]!r}; choose from {', '.join(known)}")
    return tuple(known[n] for n in names)


def _measure(row: Row, args: argparse.Namespace) -> dict[str, Any]:
    from backend.batch.executor import Executor
    from backend.batch.options import executor_config
    from backend.loop.contract import Controller
    from backend.scenarios.episode import SeedJob, run_seed
    from backend.scenarios.report import summarise
    from backend.scenarios.types import RunConfig
    from backend.vision.config import ThresholdMethod
    from hardware.sim.perturb import Perturbations

    camera = Perturbations.parse(row.perturb)
    cfg = RunConfig(
        Controller.RULE, mode="pipeline", max_frames=args.max_frames, camera=camera,
        flat_field_px=row.flat_field_px,
        threshold=ThresholdMethod(row.threshold) if row.threshold else None,
    )  # fmt: skip
    jobs = [SeedJob(row.scenario, s, cfg) for s in range(args.seed, args.seed + args.seeds)]
    with Executor(executor_config(args)) as ex:
        results = ex.map(run_seed, jobs)
    summary = summarise(results, row.scenario, "rule", mode="pipeline")
    total = summary["stage_ms"]["total"]  # type: ignore[index]
    return {
        "row": row.name,
        "scenario": row.scenario,
        "perturb": row.perturb or "none",
        "flat_field_px": row.flat_field_px,
        "threshold": row.threshold or "otsu",
        "runs": summary["runs"],
        "arrival_rate": summary["arrival_rate"],
        "collision_free_arrival_rate": summary["collision_free_arrival_rate"],
        "frame_ms": total,
        "detection": summary["detection"],
    }


HEADER = (
    "| perturbation | scene | `--perturb` | robot found % | robot err p50 / p95 px "
    "| cell recall % | cell precision % | arrival % | collision-free % "
    "| frame p50 / p99 / max ms |\n"
    "|---|---|---|---:|---:|---:|---:|---:|---:|---:|"
)


def _line(r: dict[str, Any]) -> str:
    d, t = r["detection"], r["frame_ms"]

    def px(v: float | None) -> str:
        return "–" if v is None else f"{v:.1f}"

    settings = f", `--flat-field {r['flat_field_px']:g}`" if r["flat_field_px"] else ""
    if r["threshold"] != "otsu":
        settings += f", `--threshold {r['threshold']}`"

    return (
        f"| {r['row']} | {r['scenario']} | {r['perturb']}{settings} "
        f"| {100 * d['robot_found_rate']:.1f} "
        f"| {px(d['robot_error_p50'])} / {px(d['robot_error_p95'])} "
        f"| {100 * d['obstacle_recall']:.1f} | {100 * d['obstacle_precision']:.1f} "
        f"| {100 * r['arrival_rate']:.0f} | {100 * r['collision_free_arrival_rate']:.0f} "
        f"| {t['p50']:.1f} / {t['p99']:.1f} / {t['max']:.1f} |"
    )
