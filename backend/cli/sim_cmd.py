"""``parkour sim SCENARIO``: closed-loop runs of the paper's simulated scenarios.

``--json`` prints ONE summary object (contract; :mod:`backend.scenarios.report`).  Runs use the
seeds S, S+1, …, S+N−1.  ``--paper`` runs the paper's exact settings (replan every frame
around every zone, no veto, no RL collision filter, no planning budget); ``--replan-every``,
``--plan-window`` and ``--budget-ms`` set the navigator's knobs one by one.  ``--plot`` draws
distance-to-target for every controller (and the straight-line baseline) on one axis for
seed S, with trajectories (Fig. 6C/D).  ``--perturb`` (pipeline mode) runs the hard-camera
suite's perturbations of the simulated microscope (:mod:`hardware.sim.perturb`), seeded by
each run's seed; the summary then carries detection figures.  ``--flat-field PX`` (pipeline
mode) divides the illumination out before thresholding; ``--threshold METHOD`` (pipeline mode)
picks the threshold method.  ``--flow-ul-min Q`` sets the
syringe pump of a scene with a channel (``flow-channel``, ``blood``, the phantoms) to Q
[µL/min], converted through the channel's cross-section (:class:`hardware.sim.pump.SimPump`).
Exit code 2
for bad input or an unavailable controller (``rl`` without its module or weights).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from backend.batch.options import add_executor_arguments
from backend.cli.errors import EXIT_OK, UsageError


def register(sub: Any) -> None:
    p = sub.add_parser("sim", help="run a simulated scenario closed-loop and report statistics")
    p.add_argument("scenario", help="scenario name (see --list)", nargs="?")
    p.add_argument("--list", action="store_true", help="list the scenarios and exit")
    p.add_argument("--controller", default="rule", choices=("none", "rule", "rl"))
    p.add_argument("--no-global", action="store_true", help="local only, no AGP (Fig. S10)")
    p.add_argument("--seeds", type=int, default=1, help="number of runs N")
    p.add_argument("--seed", type=int, default=0, help="first seed S")
    p.add_argument("--mode", default=None, choices=("oracle", "pipeline"), help="default oracle")
    p.add_argument(
        "--params",
        type=Path,
        default=None,
        metavar="FILE",
        help="a parameter file ([params], e.g. parkour tune's best.toml); switches override it",
    )
    p.add_argument(
        "--no-veto",
        action="store_true",
        help="turn off the navigator's collision veto (the paper's controllers alone)",
    )
    p.add_argument(
        "--paper",
        action="store_true",
        help="the paper's settings: replan every frame around every zone, no veto, "
        "no RL collision filter, no planning budget, and in oracle mode the paper's zones "
        "(docs/benchmarks.md, Closed loop)",
    )
    p.add_argument(
        "--replan-every",
        type=int,
        default=None,
        metavar="N",
        help="frames a valid plan may be kept (1 = every frame; default 10, --paper 1)",
    )
    p.add_argument(
        "--plan-window",
        type=_window,
        default=argparse.SUPPRESS,  # absent unless given ("all" is None)
        metavar="PX|all",
        help="plan around zones within PX of the robot only (default 600, --paper all)",
    )
    p.add_argument(
        "--budget-ms",
        type=float,
        default=None,
        metavar="MS",
        help="navigator CPU budget per frame; a later plan holds one frame "
        "(default 10, 0 = none; --paper none)",
    )
    p.add_argument(
        "--perturb",
        type=_perturbations,
        default=None,
        metavar="NAME=V,…",
        help="perturb the simulated camera (--mode pipeline): defocus=SIGMA_PX, drift=A, "
        "drift-period=FRAMES, vignette=V, noise=SIGMA, drop=P, latency=0-3, "
        "out-of-focus=FRACTION, rbc=FRACTION, touching=PAIRS; e.g. defocus=2.5,latency=2",
    )
    p.add_argument(
        "--flat-field",
        type=_feature_px,
        default=None,
        metavar="PX",
        help="divide the illumination out before thresholding (--mode pipeline): features up "
        "to PX px across are kept, larger ones fade ([segmentation] flat_field of a rig)",
    )
    p.add_argument(
        "--threshold",
        choices=("fixed", "otsu", "triangle", "adaptive"),
        default=None,
        help="the segmentation's threshold method (--mode pipeline; default otsu): adaptive "
        "thresholds each pixel against its neighbourhood ([segmentation] method of a rig)",
    )
    p.add_argument(
        "--flow-ul-min",
        type=_flow_rate,
        default=None,
        metavar="Q",
        help="syringe-pump rate [µL/min] of a scene with a channel, through its cross-section "
        f"(flow-channel, blood: 4.8 = 400 µm/s in the paper's chip; |Q| ≤ {MAX_FLOW_UL_MIN:g}, "
        "negative withdraws)",
    )
    p.add_argument(
        "--policy",
        type=Path,
        default=None,
        metavar="NPZ",
        help="the rl controller's weights (parkour train-escape's best.npz, or "
        "models/escape_dqn_paper.npz for the paper's recipe; default: the shipped model)",
    )
    p.add_argument("--max-frames", type=int, default=None, help="frame budget per run")
    p.add_argument("--video", type=Path, help="MP4 of the first run")
    p.add_argument("--plot", type=Path, help="distance/trajectory plot of every controller")
    p.add_argument("--json", action="store_true", help="print one JSON summary object")
    p.add_argument("--out", type=Path, help="directory for summary.json, runs.csv, traces")
    add_executor_arguments(p, default_workers=1)
    p.set_defaults(func=run)


def _window(text: str) -> float | None:
    if text.lower() in ("all", "none"):
        return None
    value = float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"the plan window must be positive or 'all', got {text}")
    return value


#: The largest pump rate ``--flow-ul-min`` accepts [µL/min]: 10× the paper's (ū = 4 mm/s in
#: its chip, a cell on the axis crossing 380 px a frame, beyond what 25 fps can follow).
MAX_FLOW_UL_MIN = 48.0


def _flow_rate(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"needs a number of µL/min, got {text!r}") from None
    if not math.isfinite(value) or abs(value) > MAX_FLOW_UL_MIN:
        raise argparse.ArgumentTypeError(
            f"must be a finite rate within ±{MAX_FLOW_UL_MIN:g} µL/min, got {text}"
        )
    return value


def _feature_px(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"needs a size in px, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a finite size > 0 px, got {text}")
    return value


def _perturbations(text: str) -> Any:
    from hardware.sim.perturb import Perturbations

    try:
        return Perturbations.parse(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def nav_settings(args: argparse.Namespace) -> Any:
    """The run's :class:`backend.scenarios.types.NavSettings`: the product's defaults, or the
    paper's with ``--paper``; explicit switches override either."""
    from dataclasses import replace

    from backend.scenarios.types import NavSettings

    nav = NavSettings.paper() if args.paper else NavSettings()
    file = getattr(args, "file_params", None)
    if file is not None:
        nav = file.nav_settings(nav)
    if args.replan_every is not None:
        if args.replan_every < 1:
            raise UsageError(f"--replan-every must be at least 1, got {args.replan_every}")
        nav = replace(nav, replan_every=args.replan_every)
    if hasattr(args, "plan_window"):
        nav = replace(nav, plan_window=args.plan_window)
    if args.budget_ms is not None:
        if not args.budget_ms >= 0:
            raise UsageError(f"--budget-ms must be 0 or positive, got {args.budget_ms}")
        nav = replace(nav, frame_budget_ms=args.budget_ms or None)
    if args.policy is not None:
        if not args.policy.is_file():
            raise UsageError(f"--policy {args.policy}: no such weights file")
        nav = replace(nav, policy=str(args.policy))
    return nav


def run(args: argparse.Namespace) -> int:
    from backend.scenarios.registry import SCENARIOS, get_scenario

    if args.list:
        for spec in SCENARIOS.values():
            print(f"{spec.name:20s} {spec.help}")
        return EXIT_OK
    if args.scenario is None:
        raise UsageError("a scenario is required (see parkour sim --list)")
    try:
        spec = get_scenario(args.scenario)
    except KeyError as exc:
        raise UsageError(str(exc.args[0])) from exc
    spec = _apply_params(spec, args)
    if args.flow_ul_min is not None:
        from dataclasses import replace

        spec = replace(spec, flow_ul_min=args.flow_ul_min)
        try:  # the scene must have a channel (checked on the first seed)
            spec.scene(args.seed)
        except ValueError as exc:
            raise UsageError(f"--flow-ul-min: {exc}") from exc
    if args.seeds < 1 or (args.max_frames is not None and args.max_frames < 1):
        raise UsageError("--seeds and --max-frames must be positive")
    pipeline_only = ((args.perturb, "--perturb"), (args.flat_field, "--flat-field"),
                     (args.threshold, "--threshold"))  # fmt: skip
    for given, name in pipeline_only:
        if given is not None and args.mode != "pipeline":
            raise UsageError(f"{name} needs --mode pipeline (the oracle never sees a frame)")
    if args.perturb is not None and args.perturb.touching:
        from hardware.sim.scenes import with_touching

        try:  # the scene must have room for the pairs (checked on the first seed)
            with_touching(spec.scene(args.seed), args.perturb.touching, args.seed)
        except ValueError as exc:
            raise UsageError(f"--perturb touching={args.perturb.touching}: {exc}") from exc
    return _run_batch(spec, args)


def _apply_params(spec: Any, args: argparse.Namespace) -> Any:
    """``--params FILE``: its scenario settings (α, γ, g) on ``spec``, and what the switches
    left at their defaults (mode, frame budget, veto, AGP) on ``args``; the navigator's
    settings are read by :func:`nav_settings`.  Without a file only ``--mode`` is resolved."""
    from dataclasses import replace

    from backend.batch.jobs import SCENARIO_PARAMS
    from backend.param_file import ParamFileError, load_params

    args.file_params = None
    if args.params is not None:
        try:
            args.file_params = load_params(args.params)
        except ParamFileError as exc:
            raise UsageError(str(exc)) from exc
        given = args.file_params.given()
        spec = replace(spec, **{k: given[k] for k in SCENARIO_PARAMS if k in given})
        args.mode = args.mode or given.get("mode")
        if args.max_frames is None:
            args.max_frames = given.get("max_frames")
        args.no_veto = args.no_veto or given.get("veto") is False
        args.no_global = args.no_global or given.get("use_global") is False
    args.mode = args.mode or "oracle"
    return spec


def _run_batch(spec: Any, args: argparse.Namespace) -> int:
    from dataclasses import asdict

    from tqdm import tqdm

    from backend.batch.executor import Executor, ExecutorError
    from backend.batch.jobs import SCENARIO_PARAMS
    from backend.batch.options import executor_config
    from backend.loop.contract import Controller
    from backend.loop.controllers import ControllerUnavailable
    from backend.scenarios.episode import SeedJob, run_scenario, run_seed
    from backend.scenarios.report import VideoSink, summarise, write_outputs
    from backend.scenarios.types import RunConfig
    from backend.vision.config import ThresholdMethod
    from hardware.sim.perturb import Perturbations

    cfg = RunConfig(
        Controller(args.controller),
        not args.no_global,
        args.mode,
        args.max_frames,
        not (args.no_veto or args.paper),
        nav_settings(args),
        args.perturb or Perturbations(),
        paper_zones=args.paper,
        flat_field_px=args.flat_field or 0.0,
        threshold=None if args.threshold is None else ThresholdMethod(args.threshold),
    )
    results = []
    seeds = list(range(args.seed, args.seed + args.seeds))
    bar = tqdm(
        total=len(seeds), desc=spec.name, unit="run", disable=args.seeds < 2, file=sys.stderr
    )
    try:
        if args.video:  # the first seed renders its video here, the rest go to the executor
            sink = VideoSink(args.video)
            try:
                results.append(run_scenario(spec, seeds.pop(0), cfg, sink, render=True))
            finally:
                sink.close()
            bar.update()
        settings = tuple((k, getattr(spec, k)) for k in (*SCENARIO_PARAMS, "flow_ul_min"))
        jobs = [SeedJob(spec.name, seed, cfg, settings) for seed in seeds]
        with Executor(executor_config(args)) as ex:
            results += ex.map(run_seed, jobs, on_result=lambda i, r: bar.update())
    except ControllerUnavailable as exc:
        raise UsageError(str(exc)) from exc
    except ExecutorError as exc:
        raise UsageError(str(exc)) from exc
    finally:
        bar.close()
    summary = summarise(
        results,
        spec.name,
        args.controller,
        mode=args.mode,
        use_global=not args.no_global,
        first_seed=args.seed,
        paper=args.paper,
        veto=cfg.safety_filter,
        navigator=asdict(cfg.nav),
        perturb=cfg.camera.describe(),
        **({} if spec.flow_ul_min is None else {"flow_ul_min": spec.flow_ul_min}),
        **({"flat_field_px": cfg.flat_field_px} if cfg.flat_field_px else {}),
        **({} if cfg.threshold is None else {"threshold": str(cfg.threshold)}),
    )
    if args.out:
        write_outputs(summary, results, args.out)
    if args.plot:
        _plot(spec, args)
    if args.json:
        print(json.dumps(summary))
    else:
        _print_table(summary)
    return EXIT_OK


def _plot(spec: Any, args: argparse.Namespace) -> None:
    from backend.loop.contract import Controller
    from backend.loop.controllers import ControllerUnavailable
    from backend.scenarios.episode import run_scenario
    from backend.scenarios.report import plot_comparison
    from backend.scenarios.types import RunConfig

    runs = {}
    variants = [
        ("AGP", "none", True),
        ("AGP + rule", "rule", True),
        ("AGP + RL", "rl", True),
        ("straight line", "none", False),
        (f"{args.controller} only", args.controller, False),
    ]
    for label, ctrl, use_global in variants:
        veto = not (args.no_veto or args.paper) and label != "straight line"  # pure baseline
        cfg = RunConfig(
            Controller(ctrl), use_global, args.mode, args.max_frames, veto, nav_settings(args),
            paper_zones=args.paper,
        )  # fmt: skip
        try:
            runs[label] = run_scenario(spec, args.seed, cfg)
        except ControllerUnavailable:
            continue
    targets = spec.scene(args.seed).world.snapshot().targets
    plot_comparison(runs, args.plot, f"{spec.name}, seed {args.seed}", targets)


def _print_table(summary: dict[str, Any]) -> None:
    keys = (
        "scenario",
        "controller",
        "mode",
        "runs",
        "arrival_rate",
        "collision_free_arrival_rate",
        "median_frames_to_target",
        "compute_ms_p50",
        "compute_ms_p99",
        "compute_ms_max",
        "compute_cpu_ms_max",
        "collisions_total",
        "paper",
        "navigator",
        "perturb",
    )
    for k in keys:
        print(f"{k:30s} {summary.get(k)}")
    for k, v in summary.get("detection", {}).items():
        print(f"  detection {k:20s} {v}")
    for name, pct in summary["stage_ms"].items():
        print(
            f"  stage {name:22s} p50 {pct['p50']:8.3f} ms  p99 {pct['p99']:8.3f} ms"
            f"  max {pct['max']:8.3f} ms"
        )
