"""``parkour bench agp3d``: AGP 3D (paper Algorithm 4) on seeded random sphere scenes.

Scenes: a 1000³ px cube, S = (50, 50, 50), E = (950, 950, 950) (the space diagonal,
1559 px), M ∈ {20, 40, 60, 80, 100} spheres with centres uniform in [100, 900]³ and safety
radii uniform in [40, 90] px, resampled while a sphere comes within 10 px of S or E; about
2–4 spheres block the straight line.  ``--layout corridor`` instead draws the centres
within 200 px of the line S→E (dense: most spheres crowd the ideal path).

For each scene and n ∈ {4, 8, 16, 32} planes: wall time [ms] (the minimum of
``--repeats`` calls, to damp load from other processes), CPU time [ms], length [px],
status and validity (exact segment–sphere test against every sphere).  The length
reference is OMPL Informed RRT* (or RRT*) in 3D with a long budget plus simplification,
on the first ``--ref-scenes`` scenes per M.  Writes runs.csv, summary.csv and
summary.json to ``--out``.
"""

from __future__ import annotations

import argparse
import csv
import json
import statistics
import time
from pathlib import Path
from typing import Any

HELP = "AGP 3D on random sphere scenes: time, length, validity vs an OMPL 3D reference"
SPHERES = (20, 40, 60, 80, 100)
PLANES = (4, 8, 16, 32)
SIZE, MARGIN = 1000.0, 50.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--runs", type=int, default=20, help="random scenes per sphere count")
    parser.add_argument("--repeats", type=int, default=3, help="timed calls per scene (min)")
    parser.add_argument("--ref-scenes", type=int, default=5, help="scenes per M with a reference")
    parser.add_argument("--ref-budget", type=float, default=2.0, help="OMPL budget [s]")
    parser.add_argument(
        "--ref-planner", choices=("informed-rrtstar", "rrtstar"), default="informed-rrtstar"
    )
    parser.add_argument("--layout", choices=("uniform", "corridor"), default="uniform")
    parser.add_argument("--seed", type=int, default=0, help="base seed of the scenes")
    parser.add_argument("--out", default="out/bench-agp3d", help="output directory")
    parser.add_argument("--json", action="store_true", help="print the summary rows as JSON")


def sphere_scene(spheres: int, seed: int, layout: str = "uniform") -> Any:
    """One seeded scene as a 3D :class:`planners.types.Problem` (module docstring)."""
    import numpy as np

    from planners.types import Problem

    rng = np.random.default_rng(seed)
    start, goal = np.full(3, MARGIN), np.full(3, SIZE - MARGIN)
    centres, radii = np.zeros((0, 3)), np.zeros(0)
    while len(radii) < spheres:
        c = _centres(rng, spheres, start, goal) if layout == "corridor" else _uniform(rng, spheres)
        r = rng.uniform(40.0, 90.0, spheres)
        far = np.minimum(np.linalg.norm(c - start, axis=1), np.linalg.norm(c - goal, axis=1))
        ok = far > r + 10.0
        centres, radii = np.vstack([centres, c[ok]]), np.concatenate([radii, r[ok]])
    return Problem.create(start, goal, centres[:spheres], radii[:spheres], [SIZE] * 3)


def _uniform(rng: Any, k: int) -> Any:
    return rng.uniform(100.0, SIZE - 100.0, (k, 3))


def _centres(rng: Any, k: int, start: Any, goal: Any) -> Any:
    """Centres uniform in a cylinder of radius 200 px around S→E [px]."""
    import numpy as np

    d = (goal - start) / np.linalg.norm(goal - start)
    a = np.cross(d, [1.0, 0.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(d, a)
    t = rng.uniform(0.05, 0.95, k)
    rho, ang = 200.0 * np.sqrt(rng.uniform(0.0, 1.0, k)), rng.uniform(0.0, 2 * np.pi, k)
    off = rho[:, None] * (np.cos(ang)[:, None] * a + np.sin(ang)[:, None] * b)
    return start + t[:, None] * (goal - start) + off


def run(args: argparse.Namespace) -> int:
    from backend.cli.errors import UsageError

    if args.runs < 1 or args.repeats < 1 or args.ref_scenes < 0 or args.ref_budget <= 0:
        raise UsageError("need --runs ≥ 1, --repeats ≥ 1, --ref-scenes ≥ 0, --ref-budget > 0")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows, reference = _sweep(args)
    summary = _summarise(rows, reference)
    _write_csv(rows, out / "runs.csv")
    _write_csv(summary, out / "summary.csv")
    (out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    if args.json:
        print(json.dumps(summary))
    else:
        _print(summary, args)
        print(f"wrote {out}/runs.csv, summary.csv, summary.json")
    return 0 if all(r["invalid"] == 0 for r in summary) else 1


def _time_plan(problem: Any, n: int, repeats: int) -> tuple[Any, float, float]:
    from planners.agp.agp3d import plan_agp3d

    best_wall, best_cpu, plan = float("inf"), float("inf"), None
    for _ in range(repeats):
        c0, t0 = time.process_time(), time.perf_counter()
        plan = plan_agp3d(problem, n_planes=n)
        wall, cpu = (time.perf_counter() - t0) * 1e3, (time.process_time() - c0) * 1e3
        best_wall, best_cpu = min(best_wall, wall), min(best_cpu, cpu)
    return plan, best_wall, best_cpu


def _sweep(args: argparse.Namespace) -> tuple[list[dict[str, Any]], dict[tuple[int, int], float]]:
    from benchmarks import _ompl3d
    from planners.geometry import path_is_valid

    use_ref = args.ref_scenes > 0 and _ompl3d.available()
    _time_plan(sphere_scene(20, args.seed, args.layout), 16, 1)  # warm-up (imports, caches)
    rows: list[dict[str, Any]] = []
    reference: dict[tuple[int, int], float] = {}
    for m in SPHERES:
        for k in range(args.runs):
            seed = args.seed + 1000 * m + k
            problem = sphere_scene(m, seed, args.layout)
            if use_ref and k < args.ref_scenes:
                ref = _ompl3d.solve_reference(problem, args.ref_planner, args.ref_budget, seed)
                reference[(m, seed)] = ref.length
            for n in PLANES:
                plan, wall, cpu = _time_plan(problem, n, args.repeats)
                valid = bool(plan.ok and path_is_valid(plan.waypoints, problem))
                rows.append(
                    {
                        "spheres": m,
                        "seed": seed,
                        "planes": n,
                        "status": str(plan.status),
                        "valid": valid,
                        "length": plan.length if plan.ok else None,
                        "elapsed_ms": wall,
                        "cpu_ms": cpu,
                        "planes_planned": plan.info.get("planes_planned", 0),
                        "ref_length": reference.get((m, seed)),
                    }
                )
    return rows, reference


def _median(values: list[float]) -> float | None:
    return statistics.median(values) if values else None


def _summarise(
    rows: list[dict[str, Any]], reference: dict[tuple[int, int], float]
) -> list[dict[str, Any]]:
    summary = []
    for m in SPHERES:
        for n in PLANES:
            group = [r for r in rows if r["spheres"] == m and r["planes"] == n]
            ok = [r for r in group if r["length"] is not None]
            ratios = [
                r["length"] / r["ref_length"]
                for r in ok
                if r["ref_length"] is not None and r["ref_length"] != float("inf")
            ]
            walls = sorted(r["elapsed_ms"] for r in group)
            summary.append(
                {
                    "spheres": m,
                    "planes": n,
                    "scenes": len(group),
                    "median_ms": _median(walls),
                    "p95_ms": walls[min(len(walls) - 1, int(0.95 * len(walls)))],
                    "median_cpu_ms": _median([r["cpu_ms"] for r in group]),
                    "median_length": _median([r["length"] for r in ok]),
                    "exact": sum(r["status"] == "exact" for r in group),
                    "repaired": sum(r["status"] == "repaired" for r in group),
                    "failed": len(group) - len(ok),
                    "invalid": sum(not r["valid"] for r in ok),
                    "ref_scenes": len(ratios),
                    "median_ratio_to_ref": _median(ratios),
                    "max_ratio_to_ref": max(ratios) if ratios else None,
                }
            )
    return summary


def _write_csv(rows: list[dict[str, Any]], path: Path) -> None:
    with path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def _fmt(x: float | None, spec: str) -> str:
    return "-" if x is None else format(x, spec)


def _print(summary: list[dict[str, Any]], args: argparse.Namespace) -> None:
    from benchmarks import _ompl3d

    ref = (
        f"OMPL {args.ref_planner} {args.ref_budget:g} s + simplify"
        if _ompl3d.available() and args.ref_scenes
        else "none (ompl not importable)"
    )
    head = f"AGP 3D, {args.layout} layout, {args.runs} scenes per M, min of {args.repeats} calls"
    print(f"{head}; reference: {ref}")
    print("  M   n  median ms  p95 ms  cpu ms  median L  exact rep fail inv  L/ref (med, max)")
    for r in summary:
        print(
            f"{r['spheres']:>3} {r['planes']:>3} {_fmt(r['median_ms'], '10.2f')}"
            f" {_fmt(r['p95_ms'], '7.2f')} {_fmt(r['median_cpu_ms'], '7.2f')}"
            f" {_fmt(r['median_length'], '9.1f')} {r['exact']:>6} {r['repaired']:>3}"
            f" {r['failed']:>4} {r['invalid']:>3}  {_fmt(r['median_ratio_to_ref'], '.3f')},"
            f" {_fmt(r['max_ratio_to_ref'], '.3f')} (n={r['ref_scenes']})"
        )
