"""``parkour eval-escape``: success rate and mean return (95 % CIs) of an escape policy.

``--compare A,B,...`` plays every policy on the same seeded episodes and adds, for every pair,
McNemar's exact test on success and the paired return difference with its 95 % CI
(:mod:`models.paired`).  ``--json`` prints one object: for a single policy the contract
(``policy``, ``episodes``, ``success_rate``, ``success_ci95``, ``mean_return`` plus extras);
with ``--compare`` ``{"episodes", "seed", "results": [...], "pairs": [...]}``.  The episodes
run on the batch executor (``--workers``, ``--address``: :mod:`backend.batch.escape_eval`),
with the same outcomes, episode for episode, however many workers play them.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from backend.batch.options import add_executor_arguments
from backend.cli.errors import EXIT_OK, UsageError
from models.policy import NAMED

POLICY_HELP = (
    "shipped | paper | random | rule | safe:rule | PATH.npz | safe:shipped | safe:paper | "
    "safe:PATH.npz (paper = the paper's recipe, Table S2; safe: = behind the navigator RL "
    "controller's one-step collision filter)"
)


def register(sub: Any) -> None:
    p = sub.add_parser("eval-escape", help="evaluate an escape policy on seeded episodes")
    p.add_argument("--episodes", type=int, default=1000)
    p.add_argument("--policy", default="shipped", help=POLICY_HELP)
    p.add_argument(
        "--compare",
        default=None,
        metavar="A,B,...",
        help="comma-separated policies played on the same episodes, compared pairwise",
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument(
        "--video",
        type=Path,
        default=None,
        metavar="OUT.mp4",
        help="render the first --video-episodes episodes of the training env (Movie S4(ii))",
    )
    p.add_argument("--video-episodes", type=int, default=3, metavar="N")
    add_executor_arguments(p, default_workers=1)
    p.set_defaults(func=run)


def _check(spec: str) -> None:
    path = spec.removeprefix("safe:")
    if path in (*NAMED, "random", "rule"):
        if spec.startswith("safe:") and path == "random":
            raise UsageError("safe: needs 'rule', a shipped model or a weights file, got 'random'")
        return
    if not Path(path).is_file():
        raise UsageError(f"no such policy file: {path}")


def run(args: argparse.Namespace) -> int:
    if args.episodes <= 0:
        raise UsageError("--episodes must be positive")
    if args.compare is not None:
        return _run_compare(args)
    _check(args.policy)
    if args.video is not None and args.video_episodes <= 0:
        raise UsageError("--video-episodes must be positive")
    from backend.scenarios.report import VideoSink
    from models.evaluate import concat, play, summarise

    sink = VideoSink(args.video) if args.video is not None else None
    try:
        parts = []
        shown = 0 if sink is None else min(args.video_episodes, args.episodes)
        if sink is not None:  # the rendered episodes play here, the rest on the executor
            parts.append(play(
                args.policy, episodes=shown, seed=args.seed,
                frames=lambda rgb: sink(rgb[:, :, ::-1].copy()), video_episodes=shown,
            ))  # fmt: skip
        if shown < args.episodes:
            parts += _played(args, [args.policy], first=shown)
        res = summarise(concat(parts))
    except ValueError as exc:  # malformed or pickled weights file
        raise UsageError(str(exc)) from exc
    finally:
        if sink is not None:
            sink.close()
    if sink is not None:
        print(f"video: {args.video} ({sink.frames} frames)", file=sys.stderr)
    if args.json:
        print(json.dumps(res.as_dict()))
        return EXIT_OK
    print(f"policy {res.policy}  episodes {res.episodes}  seed {res.seed}")
    _print_result(res)
    return EXIT_OK


def _played(args: argparse.Namespace, specs: list[str], first: int = 0) -> list[Any]:
    """Every policy's episodes ``first`` … ``--episodes − 1``, on the executor of the
    command line; the executor's own errors are usage errors."""
    from backend.batch.escape_eval import evaluate_on
    from backend.batch.executor import Executor, ExecutorError
    from backend.batch.options import executor_config

    try:
        with Executor(executor_config(args)) as ex:
            n = args.episodes - first
            return [evaluate_on(ex, spec, n, args.seed, first) for spec in specs]
    except ExecutorError as exc:
        raise UsageError(str(exc)) from exc


def _print_result(res: Any) -> None:
    lo, hi = res.success_ci95
    rlo, rhi = res.return_ci95
    print(f"success rate {res.success_rate:.1%}  (95% CI {lo:.1%}–{hi:.1%})")
    print(f"mean return  {res.mean_return:.2f}  (95% CI {rlo:.2f} – {rhi:.2f})")
    print(
        f"collisions {res.collision_rate:.1%}  truncations {res.truncation_rate:.1%}  "
        f"mean length {res.mean_length:.1f} steps  ({res.elapsed_s:.1f} s)"
    )


def _run_compare(args: argparse.Namespace) -> int:
    specs = [s.strip() for s in args.compare.split(",") if s.strip()]
    if len(specs) < 2 or len(set(specs)) != len(specs):
        raise UsageError("--compare needs at least two distinct policies, e.g. shipped,rule")
    for spec in specs:
        _check(spec)
    from models.evaluate import summarise
    from models.paired import compare_all

    try:
        outcomes = _played(args, specs)
    except ValueError as exc:
        raise UsageError(str(exc)) from exc
    results = [summarise(o) for o in outcomes]
    pairs = compare_all(outcomes)
    if args.json:
        doc = {
            "episodes": args.episodes,
            "seed": args.seed,
            "results": [r.as_dict() for r in results],
            "pairs": [p.as_dict() for p in pairs],
        }
        print(json.dumps(doc))
        return EXIT_OK
    print(f"paired comparison  episodes {args.episodes}  seed {args.seed}")
    for res in results:
        print(f"\n[{res.policy}]")
        _print_result(res)
    print()
    for p in pairs:
        dlo, dhi = p.success_diff_ci95
        rlo, rhi = p.return_diff_ci95
        print(
            f"{p.a} vs {p.b}: only {p.a} {p.only_a}, only {p.b} {p.only_b}, "
            f"McNemar p = {p.mcnemar_p:.3g}; success diff {p.success_diff:+.2%} "
            f"({dlo:+.2%} – {dhi:+.2%}); return diff {p.return_diff:+.2f} "
            f"({rlo:+.2f} – {rhi:+.2f}, p = {p.return_diff_p:.3g})"
        )
    return EXIT_OK
