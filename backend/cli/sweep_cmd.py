"""``parkour sweep SPEC.toml``: scenario families × controllers × parameters × seeds.

Episodes run on the batch executor (:mod:`backend.batch.executor`): ``--workers 1`` in this
process, otherwise a local Ray or, with ``--address`` / ``RAY_ADDRESS``, a cluster.  Rows go
to ``OUT/episodes/*.parquet`` (one per episode, every parameter and outcome); a rerun skips
the finished cells.  ``OUT/report.md`` and ``OUT/arrival.png`` give collision-free arrival
(Wilson 95 % CI), time to target and per-frame time per configuration.  The spec format is
in :mod:`backend.batch.spec`.  ``--bench`` measures Fig. 6A throughput in-process and on Ray
instead.  Exit code 2 for a bad spec or an unavailable controller.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from backend.cli.errors import EXIT_OK, UsageError

if TYPE_CHECKING:
    from backend.batch.executor import Executor
    from backend.batch.heldout import HeldOut
    from backend.batch.spec import SweepSpec


def register(sub: Any) -> None:
    from backend.batch.options import add_executor_arguments

    p = sub.add_parser("sweep", help="run a parameter sweep of scenario episodes (Ray)")
    p.add_argument("spec", nargs="?", type=Path, help="the sweep file (TOML)")
    p.add_argument("--out", type=Path, help="output directory (default out/sweeps/NAME)")
    p.add_argument("--dry-run", action="store_true", help="validate, count the cells, exit")
    p.add_argument("--report-only", action="store_true", help="rewrite the report, run nothing")
    p.add_argument("--no-plot", action="store_true", help="Markdown report without the plot")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument(
        "--bench",
        action="store_true",
        help="measure Fig. 6A episodes/s in-process and on a local Ray (1 and --workers)",
    )
    p.add_argument("--bench-seeds", type=int, default=8, metavar="N", help="episodes per run")
    add_executor_arguments(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.bench:
        return _bench(args)
    if args.spec is None:
        raise UsageError("a sweep file is required (or --bench)")
    from backend.batch.executor import Executor, ExecutorError
    from backend.batch.heldout import heldout_lines, read_heldout
    from backend.batch.options import executor_config
    from backend.batch.paired import paired_controllers, paired_lines
    from backend.batch.report import write_report
    from backend.batch.spec import SpecError, load_sweep
    from backend.batch.store import read_table
    from backend.batch.sweep import plan_cells, run_sweep
    from backend.loop.controllers import ControllerUnavailable

    try:
        spec = load_sweep(args.spec)
        config = executor_config(args)
        mode = config.mode
    except (SpecError, ExecutorError) as exc:
        raise UsageError(str(exc)) from exc
    out = args.out or Path("out/sweeps") / spec.name
    if args.dry_run:
        cells = plan_cells(spec)
        configs = len({c.config_id for c in cells})
        print(
            f"{spec.name}: {configs} configurations × {len(spec.seed_list())} seeds = "
            f"{len(cells)} cells → {out}"
        )
        return EXIT_OK
    wall, held = None, None
    if not args.report_only:
        try:
            with Executor(config) as ex:
                print(f"{spec.name}: {mode}, {ex.cpus} CPU(s) → {out}", file=sys.stderr)
                done = run_sweep(spec, out, ex, progress=not args.no_progress)
                print(
                    f"{done.ran} episodes run, {done.skipped} skipped (already done) in "
                    f"{done.wall_s:.1f} s"
                )
                held = _heldout(spec, out, ex)
        except ControllerUnavailable as exc:
            raise UsageError(str(exc)) from exc
        wall = done.wall_s
    rows = read_table(out).to_pylist()
    if not rows:
        raise UsageError(f"{out} holds no episodes yet")
    if held is None:
        held = read_heldout(out)
    extra = [*paired_lines(paired_controllers(rows)), *heldout_lines(spec, held)]
    report = write_report(spec.name, rows, out, wall, with_plot=not args.no_plot, extra=extra)
    print(f"report: {report}")
    return EXIT_OK


def _heldout(spec: SweepSpec, out: Path, ex: Executor) -> dict[str, HeldOut] | None:
    """With a ``[heldout]`` table: per controller, the best configuration against the
    defaults on the held-out seeds (written to ``OUT/heldout.json`` and ``best-C.toml``)."""
    from backend.batch.heldout import best_point, compare, read_heldout, write_heldout
    from backend.batch.store import read_table

    scenes = spec.heldout_scenes()
    if scenes is None:
        return None
    rows = read_table(out).to_pylist()
    before = read_heldout(out) or {}
    held: dict[str, HeldOut] = {}
    for controller in spec.controllers:
        best, defaults = best_point(spec, rows, controller), spec.fixed.given()
        if controller in before and before[controller].played(best, defaults, scenes):
            print(f"held out, {controller}: unchanged since the last run", file=sys.stderr)
            held[controller] = before[controller]
            continue
        print(f"held out, {controller}: the best configuration {best} against the defaults",
              file=sys.stderr)  # fmt: skip
        held[controller] = compare(ex, controller, best, defaults, scenes)
    write_heldout(out, held)
    return held


def _bench(args: argparse.Namespace) -> int:
    from backend.batch.bench import measure

    if args.address:
        raise UsageError("--bench measures this machine; it does not take --address")
    workers = sorted({1, args.workers or 2})
    measure(args.bench_seeds, workers, temp_dir=args.ray_temp_dir)
    return EXIT_OK
