"""``parkour eval-escape``: success rate and mean return (95 % CIs) of an escape policy."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from backend.cli.errors import EXIT_OK, UsageError


def register(sub: Any) -> None:
    p = sub.add_parser("eval-escape", help="evaluate an escape policy on seeded episodes")
    p.add_argument("--episodes", type=int, default=1000)
    p.add_argument(
        "--policy",
        default="shipped",
        help="shipped | random | rule | PATH.npz | safe:shipped | safe:PATH.npz "
        "(safe: = the navigator's RL controller with its one-step collision filter)",
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def _check(spec: str) -> None:
    path = spec.removeprefix("safe:")
    if path in ("shipped", "random", "rule"):
        if spec.startswith("safe:") and path != "shipped":
            raise UsageError(f"safe: needs a weights file or 'shipped', got {path!r}")
        return
    if not Path(path).is_file():
        raise UsageError(f"no such policy file: {path}")


def run(args: argparse.Namespace) -> int:
    if args.episodes <= 0:
        raise UsageError("--episodes must be positive")
    _check(args.policy)
    from models.evaluate import evaluate

    try:
        res = evaluate(args.policy, episodes=args.episodes, seed=args.seed)
    except ValueError as exc:  # malformed or pickled weights file
        raise UsageError(str(exc)) from exc
    if args.json:
        print(json.dumps(res.as_dict()))
        return EXIT_OK
    lo, hi = res.success_ci95
    rlo, rhi = res.return_ci95
    print(f"policy {res.policy}  episodes {res.episodes}  seed {res.seed}")
    print(f"success rate {res.success_rate:.1%}  (95% CI {lo:.1%}–{hi:.1%})")
    print(f"mean return  {res.mean_return:.2f}  (95% CI {rlo:.2f} – {rhi:.2f})")
    print(
        f"collisions {res.collision_rate:.1%}  truncations {res.truncation_rate:.1%}  "
        f"mean length {res.mean_length:.1f} steps  ({res.elapsed_s:.1f} s)"
    )
    return EXIT_OK
