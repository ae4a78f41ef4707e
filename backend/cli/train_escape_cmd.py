"""``parkour train-escape``: train the DQN escape controller (paper Table S2 / Algorithm 5).

One recipe and one seed train here, with a progress bar; several recipes or ``--seeds K`` run
one training per recipe and seed on the batch executor (``--workers``, ``--address``) and
write a report of the learning curves as mean ± spread (``backend.batch.train_seeds``)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING, Any

from backend.cli.errors import EXIT_OK, UsageError

if TYPE_CHECKING:
    from backend.batch.train_seeds import TrainEnv

PRESET_NAMES = ("paper", "strong", "strong-derived")


def register(sub: Any) -> None:
    p = sub.add_parser("train-escape", help="train the DQN local escape controller (SB3)")
    p.add_argument(
        "--preset", choices=PRESET_NAMES, nargs="+", default=["paper"], help="one or more recipes"
    )
    p.add_argument("--steps", type=int, default=None, help="env steps (default: the preset's)")
    p.add_argument("--seed", type=int, default=0, help="the first seed")
    p.add_argument(
        "--seeds",
        type=int,
        default=1,
        metavar="K",
        help="seeds SEED … SEED+K−1 of each recipe",
    )
    p.add_argument(
        "--env",
        choices=("paper", "nav"),
        default="paper",
        help="the paper's env (Escape-v0) or the navigator in the loop (NavEscape-v0)",
    )
    p.add_argument(
        "--families",
        nargs="+",
        metavar="NAME",
        default=None,
        help="--env nav: the scene families to train on (default: all; hold the others out)",
    )
    p.add_argument("--out", type=Path, default=Path("out/dqn"))
    p.add_argument(
        "--vec", choices=("subproc", "dummy"), default="subproc", help="vectorised env kind"
    )
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    from backend.batch.options import add_executor_arguments

    add_executor_arguments(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.steps is not None and args.steps <= 0:
        raise UsageError("--steps must be positive")
    if args.seeds < 1:
        raise UsageError("--seeds must be at least 1")
    if len(set(args.preset)) != len(args.preset):
        raise UsageError("--preset names a recipe twice")
    env = _train_env(args)
    from models.presets import PRESETS

    try:
        from models.train import train
    except ImportError as exc:
        raise UsageError(
            f"training needs the [train] extra ({exc.name} is missing): "
            "pip install -e '.[train]' (make does)"
        ) from exc

    if len(args.preset) > 1 or args.seeds > 1:
        return _run_many(args, env)
    result = train(
        PRESETS[args.preset[0]],
        args.out,
        seed=args.seed,
        steps=args.steps,
        vec=args.vec,
        progress=not args.no_progress,
        env_id=env.env_id,
        env_kwargs=env.env_kwargs(),
        eval_kwargs=env.eval_kwargs(),
    )
    best_s, best_r = result.best
    rnd_s, rnd_r = result.random_baseline
    print(f"preset {args.preset[0]}{env.suffix}  seed {args.seed}  out {result.out}")
    print(f"wall time {result.wall_time_s:.1f} s")
    print(f"best eval: success {best_s:.1%}  mean return {best_r:.2f}")
    print(f"random baseline: success {rnd_s:.1%}  mean return {rnd_r:.2f}")
    return EXIT_OK


def _train_env(args: argparse.Namespace) -> TrainEnv:
    """The env of ``--env`` and ``--families`` (UsageError for an unknown family)."""
    from backend.batch.train_seeds import TrainEnv

    if args.families is None:
        return TrainEnv(args.env)
    if args.env != "nav":
        raise UsageError("--families needs --env nav (the paper's env has one arena)")
    from backend.scenarios.nav_escape_env import FAMILIES

    unknown = [f for f in args.families if f not in FAMILIES]
    if unknown:
        raise UsageError(f"unknown family {unknown[0]!r}; choose from {', '.join(FAMILIES)}")
    return TrainEnv("nav", tuple(dict.fromkeys(args.families)))


def _run_many(args: argparse.Namespace, env: TrainEnv) -> int:
    from tqdm import tqdm

    from backend.batch.executor import Executor, ExecutorError
    from backend.batch.options import executor_config
    from backend.batch.train_seeds import TrainJob, TrainOutcome, by_recipe, train_seeds
    from models.presets import PRESETS

    jobs = [
        TrainJob(PRESETS[name], seed, args.steps, env)
        for name in args.preset
        for seed in range(args.seed, args.seed + args.seeds)
    ]
    try:
        executor = Executor(executor_config(args))
    except ExecutorError as exc:
        raise UsageError(str(exc)) from exc
    bar = tqdm(total=len(jobs), unit="run", disable=args.no_progress, dynamic_ncols=True)

    def arrived(o: TrainOutcome) -> None:
        bar.update(1)
        bar.set_postfix_str(f"{o.recipe}-seed{o.seed} best {o.best_success:.1%}")

    with executor as ex:
        outcomes = train_seeds(ex, jobs, args.out, on_result=arrived)
    bar.close()
    for recipe, runs in by_recipe(outcomes).items():
        best = [o.best_success for o in runs]
        print(f"{recipe}: {len(runs)} seeds, best success " + " ".join(f"{b:.1%}" for b in best))
    print(f"report {args.out / 'report.md'}")
    return EXIT_OK
