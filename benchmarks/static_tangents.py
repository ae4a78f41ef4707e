"""The exact planner's table of static bitangents on the repairs of phantom runs (issue 15 item 5).

For every scene of ``--scenes`` and seed of ``--seeds`` it runs the oracle closed loop (the
rule controller and the scene's AGP navigator, as ``parkour sim`` does, without video) for at
most ``--frames`` frames and records every call AGP makes to the exact planner (its repairs:
the offending stretch, then the whole leg; :func:`planners.agp.agp2d._repair_with_optimal`),
in order.  Then it replays each run's calls through :func:`planners.exact.optimal.plan_optimal`
without and with a table (one :class:`planners.exact.static_tangents.StaticTangents` per run,
fed its calls in order), interleaved call by call in this process (which goes first
alternates), each call timed in thread CPU time: once without a deadline (the whole cost),
once with ``--deadline-ms`` (8: the navigator's frame budget) for the statuses.

Printed: per variant, p50, p95, p99 and max per call [ms] and their ratios (without / with);
statuses with the deadline; the table's resets; and the calls whose optimum with the table
differs from the one without by more than 1e-9 of the length (0 expected).
"""

from __future__ import annotations

import argparse
from collections import Counter
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

HELP = "exact-planner repairs of phantom runs with and without the static-bitangent table"
SCENES = ("vascular-phantom", "curved-phantom")
#: seeds of the recorded runs: none of them was looked at while the table was built
SEEDS = tuple(range(3000, 3008))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenes", nargs="+", default=list(SCENES), help="phantom scenarios")
    parser.add_argument("--seeds", type=int, nargs="+", default=list(SEEDS), help="run seeds")
    parser.add_argument("--frames", type=int, default=1500, help="frames per run, at most")
    parser.add_argument("--deadline-ms", type=float, default=8.0, help="budget per call [ms]")


@contextmanager
def recorded_repairs(calls: list[tuple[Any, float]]) -> Iterator[None]:
    """While inside, every call of AGP's repairs to the exact planner appends its (problem,
    spacing) to ``calls`` (AGP's reference to :func:`plan_optimal` is wrapped, then restored)."""
    from planners.agp import agp2d

    original = getattr(agp2d, "plan_optimal")  # noqa: B009 (not re-exported)

    def recording(problem: Any, **kwargs: Any) -> Any:
        calls.append((problem, kwargs["spacing"]))
        return original(problem, **kwargs)

    setattr(agp2d, "plan_optimal", recording)  # noqa: B010 (a module's function, while inside)
    try:
        yield
    finally:
        setattr(agp2d, "plan_optimal", original)  # noqa: B010


def _record(scene: str, seed: int, frames: int) -> list[tuple[Any, float]]:
    from backend.scenarios.episode import run_scenario
    from backend.scenarios.registry import get_scenario
    from backend.scenarios.types import RunConfig

    calls: list[tuple[Any, float]] = []
    with recorded_repairs(calls):
        run_scenario(get_scenario(scene), seed, RunConfig(max_frames=frames))
    return calls


def _timed(problem: Any, spacing: float, tangents: Any, deadline_ms: float | None) -> Any:
    import time

    from planners.exact.optimal import plan_optimal
    from planners.types import Deadline

    until = None if deadline_ms is None else Deadline.after_ms(deadline_ms)
    t0 = time.thread_time()
    plan = plan_optimal(problem, spacing=spacing, until=until, tangents=tangents)
    return plan, (time.thread_time() - t0) * 1e3


def _replay(
    calls: list[tuple[Any, float]], deadline_ms: float | None
) -> tuple[list[float], list[float], list[str], list[str], int, int]:
    """(ms without, ms with, statuses without, statuses with, resets, optima that differ)."""
    from planners.exact.static_tangents import StaticTangents

    tangents = StaticTangents()
    plain_ms, table_ms, plain_st, table_st = [], [], [], []
    differ = 0
    for k, (problem, spacing) in enumerate(calls):
        order = (None, tangents) if k % 2 == 0 else (tangents, None)
        got = {id(t): _timed(problem, spacing, t, deadline_ms) for t in order}
        (a, ta), (b, tb) = got[id(None)], got[id(tangents)]
        plain_ms.append(ta)
        table_ms.append(tb)
        plain_st.append(a.status.value)
        table_st.append(b.status.value)
        if a.ok and b.ok:
            scale = max(1.0, float(a.info["optimum"]))
            differ += abs(float(a.info["optimum"]) - float(b.info["optimum"])) > 1e-9 * scale
    return plain_ms, table_ms, plain_st, table_st, tangents.resets, differ


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from backend.cli.errors import UsageError
    from planners.exact.optimal import load_kernel

    if args.frames < 1 or args.deadline_ms <= 0:
        raise UsageError("--frames must be ≥ 1 and --deadline-ms > 0")
    load_kernel()
    runs = []
    for scene in args.scenes:
        for seed in args.seeds:
            calls = _record(scene, seed, args.frames)
            sizes = [len(p.radii) for p, _ in calls]
            print(f"{scene} seed {seed}: {len(calls)} exact-planner calls, circles {sizes[:1]}…")
            runs.append(calls)
    full: dict[str, list[float]] = {"without": [], "with": []}
    capped: dict[str, list[float]] = {"without": [], "with": []}
    statuses: dict[str, Counter[str]] = {"without": Counter(), "with": Counter()}
    resets = differ = 0
    for calls in runs:
        a, b, _, _, n_reset, n_differ = _replay(calls, None)
        full["without"] += a
        full["with"] += b
        resets += n_reset
        differ += n_differ
        a, b, sa, sb, _, n_differ = _replay(calls, args.deadline_ms)
        capped["without"] += a
        capped["with"] += b
        statuses["without"].update(sa)
        statuses["with"].update(sb)
        differ += n_differ
    total = len(full["without"])
    print(f"\n{total} calls in {len(runs)} runs; thread CPU time per call [ms]")
    if total == 0:
        return 0
    qs = (50, 95, 99, 100)
    for label, times in (("no deadline", full), (f"deadline {args.deadline_ms:g} ms", capped)):
        p = {k: np.percentile(np.array(v), qs) for k, v in times.items()}
        print(f"{label}:")
        for k in ("without", "with"):
            print(f"  {k:8s} table  {_quantiles(qs, p[k], '6.2f')}")
        print(f"  ratio (without/with) {_quantiles(qs, p['without'] / p['with'], '5.2f')}")
        print(f"  sum: {sum(times['without']):.1f} vs {sum(times['with']):.1f} ms")
    for k in ("without", "with"):
        print(f"statuses {k} table (deadline {args.deadline_ms:g} ms): {dict(statuses[k])}")
    print(f"table resets: {resets}; optima that differ: {differ}")
    return 0


def _quantiles(qs: tuple[int, ...], values: Any, fmt: str) -> str:
    return "  ".join(f"p{q}={v:{fmt}}" for q, v in zip(qs, values, strict=True))
