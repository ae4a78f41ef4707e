"""``parkour plan SCENE.json``: plan one scene and print the Plan JSON (ARCHITECTURE.md).

Exit codes: 0 planned; 3 no path (``failed``, ``infeasible``, ``timeout``, start, goal or a
waypoint in collision; ``waypoint_in_collision`` adds ``waypoint_index``, 0-based); 2 bad
input, including a start, goal or waypoint outside the frame.
"""

from __future__ import annotations

import argparse
import json
import math
from typing import Any

from backend.cli.errors import EXIT_NO_PATH, EXIT_OK, UsageError


def register(sub: Any) -> None:
    parser = sub.add_parser("plan", help="plan a path through a scene JSON file")
    parser.add_argument("scene", help="scene JSON file (ARCHITECTURE.md contract)")
    parser.add_argument(
        "--planner",
        default="agp",
        help="agp, agp-faithful, optimal, wastar, pso, rrt (3D scenes: agp, i.e. agp3d)",
    )
    parser.add_argument("--alpha", type=float, default=6.0, help="AGP strip factor α (Eq. 4)")
    parser.add_argument("--spacing", type=float, default=10.0, help="waypoint spacing h [px]")
    parser.add_argument("--seed", type=int, default=0, help="seed of the stochastic planners")
    parser.add_argument("--planes", type=int, default=16, help="AGP 3D: number of planes n")
    parser.add_argument("--plot", metavar="PNG", help="also draw the scene and path to PNG")
    parser.set_defaults(func=run)


def _check_options(args: argparse.Namespace) -> None:
    if args.planes < 1:
        raise UsageError(f"--planes must be at least 1, got {args.planes}")
    for name in ("alpha", "spacing"):
        value = getattr(args, name)
        if not math.isfinite(value) or value <= 0:
            raise UsageError(f"--{name} must be a positive finite number, got {value}")


def run(args: argparse.Namespace) -> int:
    from backend.scene_io import SceneError, load_scene
    from planners.registry import PlannerOptions, make_planner

    _check_options(args)
    try:
        scene = load_scene(args.scene)
    except SceneError as exc:
        raise UsageError(str(exc)) from None
    options = PlannerOptions(
        alpha=args.alpha, spacing=args.spacing, seed=args.seed, n_planes=args.planes
    )
    name = "agp3d" if scene.dim == 3 and args.planner == "agp" else args.planner
    try:
        planner = make_planner(name, options)
    except KeyError as exc:
        raise UsageError(str(exc.args[0])) from None
    except ImportError:
        raise UsageError(f"planner {args.planner!r} is not available in this build") from None
    try:
        plan = planner.plan(scene.to_problem())
    except ValueError as exc:
        raise UsageError(f"planner {args.planner!r} cannot plan this scene: {exc}") from None
    out = plan.to_json()
    if "waypoint_index" in plan.info:
        out["waypoint_index"] = plan.info["waypoint_index"]
    print(json.dumps(out))
    if args.plot and scene.dim == 3:
        from backend.figures.scene3d import plot_scene3d

        plot_scene3d(scene, plan, args.plot)
    elif args.plot:
        from backend.figures.scene2d import plot_scene

        plot_scene(scene, plan, args.plot, alpha=args.alpha)
    return EXIT_OK if plan.ok else EXIT_NO_PATH
