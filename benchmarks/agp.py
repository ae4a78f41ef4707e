"""AGP on the paper's six arenas against the exact optimum, plus random property scenes.

Per arena and planner (agp, i.e. the ``short`` mode; agp-faithful, Algorithm 3 as written;
WA*, Fig. 3's closest rival; optimal): median elapsed over ``--runs`` runs [ms], path length
[px], ratio to the optimum, status and validity (exact segment–circle check against every
zone).  Then ``--scenes`` random property-distribution scenes count exact / repaired / failed
/ invalid AGP results.  Writes CSV, JSON and a PNG panel of the six solutions (AGP solid, the
optimum dashed).
"""

from __future__ import annotations

import argparse
import csv
import json
from collections import Counter
from pathlib import Path
from typing import Any

HELP = "AGP vs the exact optimum on the six paper arenas and random scenes"
PLANNERS = ("agp", "agp-faithful", "wastar", "optimal")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--runs", type=int, default=20, help="runs per arena and planner")
    parser.add_argument("--scenes", type=int, default=10_000, help="random property scenes")
    parser.add_argument("--seed", type=int, default=0, help="seed of the random scenes")
    parser.add_argument("--out", default="out/bench-agp", help="output directory")


def run(args: argparse.Namespace) -> int:
    from backend.cli.errors import UsageError

    if args.runs < 1 or args.scenes < 0:
        raise UsageError("--runs must be ≥ 1 and --scenes ≥ 0")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows, plans = _arena_rows(args.runs)
    _write_rows(rows, out)
    _print_table(rows)
    for name in ("agp", "agp-faithful"):
        wins, total = shorter_than(rows, name, "wastar")
        print(f"{name} shorter than wastar in {wins} of {total} arenas")
    _panel(plans, out / "arenas.png")
    counts = _random_counts(args.scenes, args.seed)
    (out / "random.json").write_text(json.dumps(counts, indent=1) + "\n")
    _print_counts(counts)
    print(f"wrote {out}/arenas.csv, arenas.json, arenas.png, random.json")
    return 0


def _arena_rows(runs: int) -> tuple[list[dict[str, Any]], dict[int, Any]]:
    import numpy as np

    from benchmarks.generators import load_arenas
    from planners.geometry import path_is_valid
    from planners.registry import make_planner

    planners = {name: make_planner(name) for name in PLANNERS}
    rows: list[dict[str, Any]] = []
    plans: dict[int, Any] = {}
    for count, scene in load_arenas().items():
        problem = scene.to_problem()
        results = {}
        for name, planner in planners.items():
            trials = [planner.plan(problem) for _ in range(runs)]
            results[name] = (trials[0], float(np.median([p.elapsed_ms for p in trials])))
        optimum = results["optimal"][0].length
        for name, (plan, median_ms) in results.items():
            rows.append(
                {
                    "arena": count,
                    "planner": name,
                    "status": str(plan.status),
                    "valid": bool(plan.ok and path_is_valid(plan.waypoints, problem)),
                    "median_ms": round(median_ms, 4),
                    "length": round(plan.length, 2),
                    "ratio": round(plan.length / optimum, 5),
                    "nodes": len(plan.nodes),
                }
            )
        plans[count] = (scene, results["agp"][0], results["optimal"][0])
    return rows, plans


def shorter_than(rows: list[dict[str, Any]], name: str, rival: str) -> tuple[int, int]:
    """(arenas where ``name``'s path is strictly shorter than ``rival``'s, arenas)."""
    length = {(r["arena"], r["planner"]): r["length"] for r in rows}
    arenas = sorted({r["arena"] for r in rows})
    return sum(length[a, name] < length[a, rival] for a in arenas), len(arenas)


def _write_rows(rows: list[dict[str, Any]], out: Path) -> None:
    with (out / "arenas.csv").open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    (out / "arenas.json").write_text(json.dumps(rows, indent=1) + "\n")


def _print_table(rows: list[dict[str, Any]]) -> None:
    print(
        f"{'arena':>5} {'planner':<12} {'status':<9} {'valid':<5} {'median ms':>10} "
        f"{'length px':>10} {'ratio':>8}"
    )
    for r in rows:
        print(
            f"{r['arena']:>5} {r['planner']:<12} {r['status']:<9} {str(r['valid']):<5} "
            f"{r['median_ms']:>10.3f} {r['length']:>10.1f} {r['ratio']:>8.4f}"
        )


def _panel(plans: dict[int, Any], path: Path) -> None:
    from backend.figures.scene2d import plot_panel

    items = [
        (
            scene,
            agp,
            f"arena {n}: agp {agp.length:.0f} px, optimum {best.length:.0f} px (pink)",
        )
        for n, (scene, agp, best) in plans.items()
    ]
    plot_panel(items, path, references=[best for _, _, best in plans.values()])


def _random_counts(scenes: int, seed: int) -> dict[str, Any]:
    """Status counts over random property scenes; 'invalid' = ok status but not clear."""
    import numpy as np

    from benchmarks.generators import random_problem
    from planners.agp.agp2d import plan_agp
    from planners.exact.optimal import plan_optimal
    from planners.geometry import path_is_valid

    rng = np.random.default_rng(seed)
    counts: dict[str, Counter[str]] = {"agp": Counter()}
    repairs: Counter[str] = Counter()
    for _ in range(scenes):
        problem = random_problem(rng)
        plan = plan_agp(problem)
        _count(counts["agp"], plan, problem, path_is_valid)
        repairs[str(plan.info.get("repair", "-"))] += 1
        if not plan.ok:  # does any path exist at all?
            exists = plan_optimal(problem).ok
            counts["agp"]["failed_but_path_exists" if exists else "failed_no_path_exists"] += 1
    return {
        "scenes": scenes,
        "seed": seed,
        **{name: dict(c) for name, c in counts.items()},
        "agp_repairs": dict(repairs),
    }


def _count(counter: Counter[str], plan: Any, problem: Any, is_valid: Any) -> None:
    counter[str(plan.status)] += 1
    if plan.ok and not is_valid(plan.waypoints, problem):
        counter["invalid"] += 1


def _print_counts(counts: dict[str, Any]) -> None:
    print(f"random property scenes (seed {counts['seed']}):")
    print(f"  agp          {json.dumps(counts['agp'], sort_keys=True)}")
    print(f"  agp repairs  {json.dumps(counts['agp_repairs'], sort_keys=True)}")
