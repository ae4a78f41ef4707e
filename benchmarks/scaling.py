"""How the planners' cost grows with the number of safety zones (issue 15 §1).

For every n of ``--n`` it draws ``--arenas`` scenes from :mod:`benchmarks.scenes` (the five
families in turn, seeds ``--seed`` + k) and plans each with every planner of ``--planners``,
interleaved per scene so that machine drift hits all planners alike.  With ``--baseline REV``
every planner of ``--planners`` that commit REV has (:mod:`benchmarks._baseline`) runs in the
same loop, as ``agp@REV``, ``optimal@REV`` ….

``--clock cpu`` times each call in CPU time of the calling thread (``time.thread_time``), which a
busy machine inflates far less than wall time; ``--repeat K`` plans each scene K times per
planner and keeps the fastest call (the plan is deterministic, so only the time differs).

Each scene is one job of the batch executor (:mod:`backend.batch.executor`): in-process with
``--workers 1`` (the default: timed jobs side by side share the cores), on a local Ray or a
cluster (``--address``) otherwise, where every worker warms its planners up once.

Printed per n and planner: time p50, p95, p99 and max [ms]; the mean length ratio to
the optimum (scenes where both succeed); statuses; and the count of *invalid* paths, i.e. an
``exact``/``repaired`` status whose waypoints do not run S→E clear of every zone and inside the
workspace (exact segment–circle test).  Then the log-log slope of p50 and p95 against n, the
ratio of each planner's p50 to the first planner's in the same run, and a plot (``--out``).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import Counter
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

HELP = "planner cost against the number of zones n, on generated scenes (p50…max, slope)"
DEFAULT_N = (10, 30, 60, 100, 200, 500, 1000)
#: The seed of the warm-up scene, outside every seed range a run uses.
WARM_SEED = 2**31 - 1


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--n", type=int, nargs="+", default=list(DEFAULT_N), help="zone counts")
    parser.add_argument("--arenas", type=int, default=200, help="generated scenes per n")
    parser.add_argument("--planners", nargs="+", default=["agp", "optimal"])
    parser.add_argument("--baseline", default=None, help="also time these planners at this commit")
    parser.add_argument("--seed", type=int, default=0, help="first scene seed")
    parser.add_argument("--out", default="out/bench-scaling.png", help="plot file (PNG/SVG)")
    parser.add_argument(
        "--clock", choices=["wall", "cpu"], default="wall", help="wall time or thread CPU time"
    )
    parser.add_argument("--repeat", type=int, default=1, help="calls per scene; the fastest counts")
    from backend.batch.options import add_executor_arguments

    add_executor_arguments(parser, default_workers=1)  # timed jobs: workers share the cores


@dataclass(frozen=True, slots=True)
class SceneJob:
    """Plan scene ``k`` of the ``n``-zone set drawn from ``seed`` with every planner."""

    n: int
    k: int
    seed: int
    planners: tuple[str, ...]
    baseline: str | None
    clock: str
    repeat: int


@dataclass(frozen=True, slots=True)
class SceneTiming:
    """One scene's figures per planner: the fastest call [ms], the path length [px] (inf
    unless exact or repaired), the status, and whether a path it gave is invalid."""

    n: int
    zones: int
    ms: dict[str, float]
    length: dict[str, float]
    status: dict[str, str]
    invalid: dict[str, bool]


def run(args: argparse.Namespace) -> int:
    from backend.cli.errors import UsageError

    if args.arenas < 1 or min(args.n) < 1 or args.repeat < 1:
        raise UsageError("--arenas, --repeat and every --n must be ≥ 1")
    jobs = [
        SceneJob(n, k, args.seed, tuple(args.planners), args.baseline, args.clock, args.repeat)
        for n in args.n
        for k in range(args.arenas)
    ]
    timings = _time_all(jobs, args)
    runners = list(timings[0].ms)
    print(f"clock: {args.clock}, fastest of {args.repeat} call(s) per scene")
    rows = [_row(n, [t for t in timings if t.n == n]) for n in args.n]
    _print_rows(rows, runners)
    slopes = _slopes(rows, runners)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    _plot(rows, runners, out)
    summary = {
        "arenas": args.arenas, "seed": args.seed, "clock": args.clock, "repeat": args.repeat,
        "rows": rows, "slopes": slopes,
    }  # fmt: skip
    out.with_suffix(".json").write_text(json.dumps(summary, indent=1) + "\n")
    invalid = sum(r["planners"][p]["invalid"] for r in rows for p in runners)
    print(f"invalid paths over all scenes and planners: {invalid}")
    print(f"wrote {out} and {out.with_suffix('.json')}")
    return 0 if invalid == 0 else 1


def _time_all(jobs: list[SceneJob], args: argparse.Namespace) -> list[SceneTiming]:
    """Every job on the batch executor behind a tqdm bar, in the jobs' order."""
    from tqdm import tqdm

    from backend.batch.executor import Executor, ExecutorError
    from backend.batch.options import executor_config
    from backend.cli.errors import UsageError

    try:
        bar = tqdm(total=len(jobs), desc="bench scaling", unit="scene", file=sys.stderr)
        with bar, Executor(executor_config(args)) as ex:
            return ex.map(time_scene, jobs, on_result=lambda _i, _r: bar.update())
    except ExecutorError as exc:
        raise UsageError(str(exc)) from exc


@cache
def _runners(names: tuple[str, ...], baseline: str | None) -> dict[str, Any]:
    """This process's planners (and ``name@REV`` for those commit REV has), warmed up on a
    scene of their own so that imports, caches and compilation stay out of the figures."""
    from benchmarks.scenes import scene_set
    from planners.registry import make_planner

    runners: dict[str, Any] = {name: make_planner(name).plan for name in names}
    if baseline:
        from benchmarks._baseline import Baseline

        old = Baseline(baseline)
        for name in names:
            if old.has(name):  # a planner newer than REV has no baseline
                runners[f"{name}@{baseline}"] = lambda problem, name=name: old.plan(name, problem)
    warm = scene_set(60, 1, seed=WARM_SEED)[0].problem
    for run_ in runners.values():
        run_(warm)
    return runners


def time_scene(job: SceneJob) -> SceneTiming:
    """Plan one scene with every planner, interleaved, each ``job.repeat`` times (the fastest
    call counts), and check every path it calls valid (exact segment–circle test)."""
    from benchmarks.scenes import FAMILIES, generate
    from planners.geometry import path_is_valid, stays_in_bounds

    clock = time.thread_time if job.clock == "cpu" else time.perf_counter
    problem = generate(FAMILIES[job.k % len(FAMILIES)], job.n, job.seed + job.k).problem
    ms, length, status, invalid = {}, {}, {}, {}
    for name, run_ in _runners(job.planners, job.baseline).items():
        best = float("inf")
        for _ in range(job.repeat):
            t0 = clock()
            plan = run_(problem)
            best = min(best, clock() - t0)
        ok = plan.status in ("exact", "repaired")
        good = path_is_valid(plan.waypoints, problem) and stays_in_bounds(plan.waypoints, problem)
        ms[name], status[name], invalid[name] = best * 1e3, str(plan.status), ok and not good
        length[name] = float(plan.length) if ok else float("inf")
    return SceneTiming(job.n, len(problem.radii), ms, length, status, invalid)


def _row(n: int, timings: list[SceneTiming]) -> dict[str, Any]:
    """The figures of one n over its scenes; lengths against the optimum (or the first)."""
    import numpy as np

    names = list(timings[0].ms)
    ref = "optimal" if "optimal" in names else names[0]
    reference = np.array([t.length[ref] for t in timings])
    return {
        "n": n,
        "zones_mean": float(np.mean([t.zones for t in timings])),
        "planners": {
            name: _stats(
                [t.ms[name] for t in timings],
                [t.length[name] for t in timings],
                reference,
                Counter(t.status[name] for t in timings),
                sum(t.invalid[name] for t in timings),
            )
            for name in names
        },
    }


def _stats(
    times: list[float], lengths: list[float], reference: Any, status: Counter[str], invalid: int
) -> dict[str, Any]:
    import numpy as np

    t = np.array(times)
    length = np.array(lengths)
    both = np.isfinite(length) & np.isfinite(reference)
    ratio = float(np.mean(length[both] / reference[both])) if both.any() else float("nan")
    p50, p95, p99 = (float(v) for v in np.percentile(t, [50, 95, 99]))
    return {
        "p50_ms": p50,
        "p95_ms": p95,
        "p99_ms": p99,
        "max_ms": float(t.max()),
        "mean_ratio": ratio,
        "status": dict(status),
        "invalid": invalid,
    }


def _print_rows(rows: list[dict[str, Any]], names: list[str]) -> None:
    first = names[0]
    print(
        f"{'n':>5} {'planner':<16} {'p50 ms':>9} {'p95 ms':>9} {'p99 ms':>9} {'max ms':>9} "
        f"{'p50/' + first:>10} {'len/opt':>8} {'invalid':>7}  statuses"
    )
    for row in rows:
        base = row["planners"][first]["p50_ms"]
        for name in names:
            s = row["planners"][name]
            print(
                f"{row['n']:>5} {name:<16} {s['p50_ms']:>9.3f} {s['p95_ms']:>9.3f} "
                f"{s['p99_ms']:>9.3f} {s['max_ms']:>9.2f} {s['p50_ms'] / base:>10.2f} "
                f"{s['mean_ratio']:>8.4f} {s['invalid']:>7}  {json.dumps(s['status'])}"
            )


def _slopes(rows: list[dict[str, Any]], names: list[str]) -> dict[str, dict[str, float]]:
    """Least-squares slope of log(cost) against log(n), per planner, for p50 and p95."""
    import numpy as np

    out: dict[str, dict[str, float]] = {}
    if len(rows) < 2:
        return out
    log_n = np.log([row["n"] for row in rows])
    for name in names:
        out[name] = {
            q: float(np.polyfit(log_n, np.log([r["planners"][name][q] for r in rows]), 1)[0])
            for q in ("p50_ms", "p95_ms")
        }
        print(
            f"log-log slope {name:<16} p50 {out[name]['p50_ms']:.2f}  p95 {out[name]['p95_ms']:.2f}"
        )
    return out


def _plot(rows: list[dict[str, Any]], names: list[str], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    n = [row["n"] for row in rows]
    for name in names:
        p50 = [row["planners"][name]["p50_ms"] for row in rows]
        p95 = [row["planners"][name]["p95_ms"] for row in rows]
        (line,) = ax.plot(n, p50, marker="o", label=f"{name} p50")
        ax.plot(n, p95, linestyle="--", color=line.get_color(), label=f"{name} p95")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("safety zones n")
    ax.set_ylabel("planning time [ms]")
    ax.set_title("planning cost against n, generated scenes")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
