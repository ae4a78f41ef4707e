"""``parkour protocol check FILE`` and ``parkour protocol run FILE``: unattended protocols
(issue #20, :mod:`backend.experiments`) from a TOML or JSON file: a list of trials, or a
built-in characterisation (``kind = "speed"``, Fig. 8D; ``kind = "flow"``, Fig. 8G).

``check`` validates the file (and its points against the frame, ``--frame W,H`` [px], the
sim's by default) and prints what it would run.  ``run`` runs it headless on the simulated
rig, in-process, through the same :class:`~backend.loop.runner.Runner` as ``parkour serve``:
one line per attempt as it ends, then each trial's success rate with its 95 % Wilson
interval, the time to target [s] and the path ratio (a characterisation: one line per step,
then the fitted parameters with their standard errors); ``--out DIR`` writes the report's
CSV, Parquet and figure (SVG, PDF).  ``--scene channel`` is the straight channel of Fig. 8A
with its simulated pump, for the flow characterisation (and trials that set a flow).  The
sim runs lock-stepped by default: every frame is rendered and processed, as fast as the loop
goes, and times (time limits too) are the sim's clock; ``--paced`` runs it at 25 fps of wall
clock, as ``parkour serve`` does.  Ctrl-C aborts the protocol (its run ends ``abort``, the
coils go to zero, the pump stops).  Exit 0 when the protocol completed, 1 when a failure rule
stopped it or it was aborted, 2 for a bad file.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from backend.cli.errors import EXIT_OK, UsageError
from backend.experiments.spec import AnyProtocol, ProtocolFileError, ProtocolSpec, load_protocol

EXIT_ENDED_EARLY = 1
SCENES = ("dense", "moving-target", "phantom", "channel")
#: The sim scenes with a channel, and so a simulated pump.
PUMPED = ("phantom", "channel")


def register(sub: Any) -> None:
    p = sub.add_parser("protocol", help="unattended protocols: check a file, or run it on the sim")
    verbs = p.add_subparsers(dest="verb", required=True, metavar="VERB")
    c = verbs.add_parser("check", help="validate a protocol file")
    c.add_argument("file", type=Path)
    c.add_argument("--frame", metavar="W,H", help="the rig's frame [px] (default: the sim's)")
    c.add_argument("--scene", default="dense", choices=SCENES)
    c.set_defaults(func=check)
    r = verbs.add_parser("run", help="run a protocol headless on the simulated rig")
    r.add_argument("file", type=Path)
    r.add_argument("--scene", default="dense", choices=SCENES)
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--pipeline", help="module:callable (default: settings / PARKOUR_PIPELINE)")
    r.add_argument("--paced", action="store_true", help="25 fps wall clock (default: lockstep)")
    r.add_argument("--data-dir", type=Path, help="keep the store here (default: a temp dir)")
    r.add_argument("--out", type=Path, metavar="DIR", help="write the report's files here")
    r.set_defaults(func=run)


def _load(path: Path, frame: tuple[int, int], pump: bool = True) -> AnyProtocol:
    """The protocol in ``path``, checked against the frame [px] (and, without a ``pump``,
    that it sets no flow); :class:`UsageError` naming every problem."""
    try:
        spec = load_protocol(path)
    except ProtocolFileError as exc:
        raise UsageError(str(exc)) from None
    problems = spec.problems(frame)
    if isinstance(spec, ProtocolSpec) and spec.uses_flow() and not pump:
        problems.append("flow_ul_min is set, but the simulated rig has no pump")
    elif spec.kind == "flow" and not pump:
        problems.append("a flow characterisation needs a pump: run it with --scene channel")
    if problems:
        raise UsageError(f"{path}: {'; '.join(problems)}")
    return spec


def _frame(text: str | None, scene: str) -> tuple[int, int]:
    if text is None:
        from backend.rig import _sim_world

        width, height = _sim_world(scene, 0).size
        return int(width), int(height)
    try:
        width, height = (int(v) for v in text.split(","))
    except ValueError:
        raise UsageError(f"--frame must be W,H in pixels, not {text!r}") from None
    if width <= 0 or height <= 0:
        raise UsageError("--frame must be positive")
    return width, height


def check(args: argparse.Namespace) -> int:
    frame = _frame(args.frame, args.scene)
    spec = _load(args.file, frame)
    if not isinstance(spec, ProtocolSpec):
        print(f"{args.file}: ok: {spec.name}: a {spec.kind} characterisation of {spec.n_steps} "
              f"steps, {spec.settle_frames} + {spec.frames} frames each (frame "
              f"{frame[0]}×{frame[1]} px)")  # fmt: skip
        return EXIT_OK
    bound = sum(t.repeats * (t.stop.time_limit_s + t.rest_s) for t in spec.trials)
    print(f"{args.file}: ok: {spec.name}: {len(spec.trials)} trials, {spec.n_repeats} repeats, "
          f"at most {bound:g} s without retries (frame {frame[0]}×{frame[1]} px)")  # fmt: skip
    for k, t in enumerate(spec.trials):
        print(f"  trial {k} {t.name or ''}: {t.repeats} × {len(t.targets)} targets, "
              f"limit {t.stop.time_limit_s:g} s, on failure {t.on_failure}")  # fmt: skip
    return EXIT_OK


def run(args: argparse.Namespace) -> int:
    import tempfile

    from backend.rig import build_sim_rig
    from backend.settings import Settings

    frame = _frame(None, args.scene)
    spec = _load(args.file, frame, pump=args.scene in PUMPED)
    extra = {"pipeline": args.pipeline} if args.pipeline else {}
    with tempfile.TemporaryDirectory() as tmp:
        data = args.data_dir or Path(tmp)
        settings = Settings(data_dir=data, sim_scene=args.scene, sim_seed=args.seed, **extra)
        rig = build_sim_rig(settings)
        if not args.paced:
            rig = _lockstep(rig)
        try:
            return _run(spec, rig, settings, args.out)
        finally:
            rig.close()


def _lockstep(rig: Any) -> Any:
    """The rig with a lock-stepped sim camera: each read steps the world once and renders it
    (with the paced camera's renderer, so ``PARKOUR_SIM_PERTURB`` applies)."""
    from dataclasses import replace

    from hardware.sim.camera import SimCamera

    rig.camera.close()
    camera = SimCamera(rig.world, rig.camera.renderer, mode="lockstep")
    return replace(rig, camera=camera, monotonic_clock=False)


def _run(spec: AnyProtocol, rig: Any, settings: Any, out: Path | None) -> int:
    from backend.experiments.flow import PumpFlow
    from backend.experiments.manager import ProtocolInvalid, ProtocolManager
    from backend.experiments.progress import ProtocolProgress, ProtocolState
    from backend.experiments.sweep_run import sweep_context
    from backend.experiments.watch import TrialWatch
    from backend.loop.pump_control import PumpControl
    from backend.loop.runner import Runner, RunnerConfig
    from backend.recording.store import Store

    store = Store(settings.db_path)
    watch = TrialWatch()
    config = RunnerConfig(lost_robot_frames=settings.lost_robot_frames,
                          monotonic_clock=rig.monotonic_clock, rig=rig.info)  # fmt: skip
    runner = Runner(rig.camera, rig.coils, rig.build_pipeline(), store, config, watch)
    pump = flow = None
    if rig.pump is not None:  # on its own thread, stopped by the E-stop, as when served
        pump = PumpControl(rig.pump, runner.event, lambda: runner.status.estop,
                           rig.max_pump_rate_ul_min, rig.channel_area_um2)  # fmt: skip
        runner.add_estop_hook(pump.stop_soon)
        pump.start()
        flow = PumpFlow(pump)
    runner.start()
    printed = [0]

    def progress(p: ProtocolProgress) -> None:
        for a in p.attempts[printed[0] :]:
            took = "" if a.duration_s is None else f" in {a.duration_s:.1f} s"
            what = (f"trial {a.trial} repeat {a.repeat} attempt {a.attempt}" if p.kind == "trials"
                    else f"step {a.repeat + 1} of {p.n_repeats}")  # fmt: skip
            print(f"{what}: {a.outcome}{took} ({a.reason}); ETA {p.eta_s or 0:.0f} s",
                  flush=True)  # fmt: skip
        printed[0] = len(p.attempts)

    manager = ProtocolManager(runner, store, watch, lambda: rig.frame_size, flow, progress,
                              sweeps=sweep_context(runner, rig, pump, flow))  # fmt: skip
    try:
        started = manager.start(spec, "parkour protocol run")
        active = manager.active
        assert active is not None
        try:
            while not active.join(0.5):
                pass
        except KeyboardInterrupt:
            print("interrupted: aborting the protocol", file=sys.stderr)
            active.abort("interrupted (Ctrl-C)")
            active.join(30)
        record = manager.get(started.id)
    except ProtocolInvalid as exc:
        raise UsageError(str(exc)) from None
    finally:
        manager.close()
        runner.close()
        if pump is not None:
            pump.close()
        store.close()
    _summary(record, out)
    return EXIT_OK if record.progress.state is ProtocolState.COMPLETED else EXIT_ENDED_EARLY


def _summary(record: Any, out: Path | None) -> None:
    from backend.experiments import report as reports
    from backend.experiments import sweep_report as sweeps

    report = sweeps.report_of(record)
    p = record.progress
    print(f"protocol {p.id} {p.name}: {p.state} ({p.reason})")
    if isinstance(report, sweeps.SweepReport):
        for q in report.parameters:
            se = "" if q.stderr is None else f" ± {q.stderr:.3g}"
            at = "" if q.frequency_hz is None else f" at {q.frequency_hz:g} Hz"
            print(f"  {q.symbol}{at} = {q.value:.4g}{se} [{q.unit}]")
    for t in [] if isinstance(report, sweeps.SweepReport) else [*report.trials, report.overall]:
        label = f"trial {t.trial} {t.name or ''}" if isinstance(t, reports.TrialSummary) else "all"
        rate = "-" if t.rate is None else f"{t.rate:.0%}"
        ttt = "-" if t.time_to_target_s is None else f"{t.time_to_target_s:.1f} s"
        ratio = "-" if t.path_ratio is None else f"{t.path_ratio:.2f}"
        print(f"  {label}: {t.successes}/{t.n} = {rate} (95 % CI {t.ci_low:.2f}-{t.ci_high:.2f}),"
              f" time to target {ttt}, path/plan {ratio}")  # fmt: skip
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        stem = f"protocol-{p.id:06d}"
        (out / f"{stem}_report.csv").write_text(sweeps.to_csv(report))
        (out / f"{stem}_report.parquet").write_bytes(sweeps.to_parquet(report))
        for fmt in ("svg", "pdf"):
            (out / f"{stem}_figure.{fmt}").write_bytes(sweeps.figure(report, record.result, fmt))
        print(f"report written to {out}/{stem}_*")
