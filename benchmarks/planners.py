"""The paper's global-planner comparison (Fig. 3) on the six arenas, with OMPL peers.

For every arena (``benchmarks/arenas/arena_{10..60}.json``), method and run it records
the path length [px], the elapsed time [ms], validity (exact segment–circle check against
every zone) and the ratio to the exact optimum (``optimal``'s polyline length).  Seeded
methods (pso, rrt, OMPL) use the run index as seed.  Methods: our planners by registry
name, OMPL bases such as ``ompl-bitstar-0.2s`` (each also yields a ``+simplify`` row), or
the groups ``core`` and ``ompl``.  Writes ``runs.csv``, ``report.md`` and Fig. 3-style PNGs;
``--json`` prints the per-run rows (contract: arena, obstacles, method, run, length,
elapsed_ms, valid, ratio_to_optimal) on stdout instead of the table.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from functools import cache
from pathlib import Path
from typing import Any

from backend.batch.options import add_executor_arguments

HELP = "AGP vs optimal, WA*, PSO, RRT and OMPL peers on the six paper arenas (Fig. 3)"
CORE = ("agp", "optimal", "wastar", "pso", "rrt")
ROW_KEYS = ("arena", "obstacles", "method", "run", "length", "elapsed_ms", "valid")
Job = tuple[int, str, int]  # (obstacle count, method, run)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--runs", type=int, default=10, help="runs per method and arena")
    parser.add_argument(
        "--methods",
        nargs="+",
        default=["core", "ompl"],
        help="planner names, OMPL bases (ompl-rrtconnect, ompl-bitstar-0.2s, …) or the "
        "groups 'core' and 'ompl' (default: core ompl; ompl is skipped if not installed)",
    )
    parser.add_argument("--arenas", nargs="+", type=int, help="obstacle counts (default all)")
    parser.add_argument("--out", default="out/bench-planners", help="output directory")
    parser.add_argument("--json", action="store_true", help="print per-run rows as JSON")
    add_executor_arguments(parser, default_workers=1)  # timed runs: workers share the cores


def expand_methods(tokens: list[str]) -> list[str]:
    """Resolve groups and check names; raises UsageError for unknown methods."""
    from backend.cli.errors import UsageError
    from benchmarks import _ompl_peers as peers
    from planners.registry import PLANNERS

    out: list[str] = []
    for token in tokens:
        if token == "core":
            names = list(CORE)
        elif token == "ompl":
            names = peers.peer_methods() if peers.available() else []
            if not names:
                print("note: ompl is not installed (pip install ompl); skipping", file=sys.stderr)
        elif token in PLANNERS or token in peers.peer_methods():
            names = [token]
        else:
            raise UsageError(f"unknown method {token!r}")
        if any(n.startswith("ompl-") for n in names) and not peers.available():
            raise UsageError("OMPL methods need the bench extra: pip install ompl")
        out += [n for n in names if n not in out]
    return out


@cache
def _problem(count: int) -> Any:
    from benchmarks.generators import load_arenas

    return load_arenas()[count].to_problem()


def run_job(job: Job) -> list[dict[str, Any]]:
    """One (arena, method, run): one row, or two for OMPL (raw and simplified).

    Rows carry ``waypoints`` (dropped before output) for the example plots.
    """
    count, method, run = job
    problem = _problem(count)
    base = {"arena": f"arena_{count}", "obstacles": count, "run": run}
    if method.startswith("ompl-"):
        from benchmarks._ompl_peers import solve_peer

        return [
            base
            | _fields(r.method, r.length, r.elapsed_ms, r.valid, "exact" if r.exact else "")
            | {"waypoints": r.waypoints}
            for r in solve_peer(problem, method, seed=run)
        ]
    from planners.geometry import path_is_valid
    from planners.registry import PlannerOptions, make_planner

    plan = make_planner(method, PlannerOptions(seed=run)).plan(problem)
    valid = plan.ok and path_is_valid(plan.waypoints, problem)
    row = _fields(method, plan.length, plan.elapsed_ms, valid, str(plan.status))
    return [base | row | {"waypoints": plan.waypoints}]


def _fields(method: str, length: float, ms: float, valid: bool, status: str) -> dict[str, Any]:
    finite = valid and math.isfinite(length)
    return {
        "method": method,
        "length": float(length) if finite else None,
        "elapsed_ms": float(ms),
        "valid": bool(valid),
        "status": status,
    }


def sweep(jobs: list[Job], args: argparse.Namespace) -> list[dict[str, Any]]:
    """Run every job on the batch executor (in-process with ``--workers 1``) behind a tqdm
    bar; workers time their runs side by side, so their times are only comparable with each
    other."""
    from tqdm import tqdm

    from backend.batch.executor import Executor, ExecutorError
    from backend.batch.options import executor_config
    from backend.cli.errors import UsageError

    try:
        bar = tqdm(total=len(jobs), desc="bench planners", unit="run", file=sys.stderr)
        with bar, Executor(executor_config(args)) as ex:
            done = ex.map(run_job, jobs, on_result=lambda _i, _r: bar.update())
    except ExecutorError as exc:
        raise UsageError(str(exc)) from exc
    return [row for rows in done for row in rows]


def add_ratios(rows: list[dict[str, Any]], optimum: dict[int, float]) -> None:
    """ratio_to_optimal = length / optimal length of that arena (None when invalid)."""
    for row in rows:
        length = row["length"]
        row["ratio_to_optimal"] = None if length is None else length / optimum[row["obstacles"]]


def run(args: argparse.Namespace) -> int:
    from backend.cli.errors import UsageError
    from benchmarks import _planners_report as report
    from benchmarks.generators import ARENA_COUNTS
    from planners.exact.optimal import plan_optimal

    if args.runs < 1:
        raise UsageError("--runs must be ≥ 1")
    counts = list(args.arenas or ARENA_COUNTS)
    if any(c not in ARENA_COUNTS for c in counts):
        raise UsageError(f"--arenas must be among {', '.join(map(str, ARENA_COUNTS))}")
    methods = expand_methods(args.methods)
    optimum = {c: plan_optimal(_problem(c)).length for c in counts}
    jobs = [(c, m, r) for c in counts for m in methods for r in range(args.runs)]
    rows = sweep(jobs, args)
    add_ratios(rows, optimum)
    rows.sort(key=lambda r: (r["obstacles"], r["method"], r["run"]))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    paths = report.write_all(rows, {c: _problem(c) for c in counts}, out)
    public = [{k: r[k] for k in (*ROW_KEYS, "ratio_to_optimal")} for r in rows]
    if args.json:
        print(json.dumps(public))
    else:
        print(report.markdown_table(rows))
    print(f"wrote {', '.join(str(p) for p in paths)}", file=sys.stderr)
    return 0
