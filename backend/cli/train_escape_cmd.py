"""``parkour train-escape``: train the DQN escape controller (paper Table S2 / Algorithm 5)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from backend.cli.errors import EXIT_OK, UsageError

PRESET_NAMES = ("paper", "strong", "strong-derived")


def register(sub: Any) -> None:
    p = sub.add_parser("train-escape", help="train the DQN local escape controller (SB3)")
    p.add_argument("--preset", choices=PRESET_NAMES, default="paper")
    p.add_argument("--steps", type=int, default=None, help="env steps (default: the preset's)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=Path("out/dqn"))
    p.add_argument(
        "--vec", choices=("subproc", "dummy"), default="subproc", help="vectorised env kind"
    )
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.steps is not None and args.steps <= 0:
        raise UsageError("--steps must be positive")
    from models.presets import PRESETS

    try:
        from models.train import train
    except ImportError as exc:
        raise UsageError(
            f"training needs the [train] extra ({exc.name} is missing): "
            "pip install -e '.[train]' (make does)"
        ) from exc

    result = train(
        PRESETS[args.preset],
        args.out,
        seed=args.seed,
        steps=args.steps,
        vec=args.vec,
        progress=not args.no_progress,
    )
    best_s, best_r = result.best
    rnd_s, rnd_r = result.random_baseline
    print(f"preset {args.preset}  seed {args.seed}  out {result.out}")
    print(f"wall time {result.wall_time_s:.1f} s")
    print(f"best eval: success {best_s:.1%}  mean return {best_r:.2f}")
    print(f"random baseline: success {rnd_s:.1%}  mean return {rnd_r:.2f}")
    return EXIT_OK
