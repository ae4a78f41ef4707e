"""``parkour tune SPEC.toml``: Ray Tune + OptunaSearch over the navigator's parameters on a
training set of scenes; the winner is compared with the defaults on held-out seeds and
families and written to ``OUT/best.toml``.  The spec format is in :mod:`backend.batch.tune`.
Tune always runs on Ray: ``--workers 1`` is a local Ray with one CPU.  Exit code 2 for a bad
spec."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from backend.cli.errors import EXIT_OK, UsageError


def register(sub: Any) -> None:
    from backend.batch.options import add_executor_arguments

    p = sub.add_parser("tune", help="tune navigator parameters with Ray Tune and Optuna")
    p.add_argument("spec", type=Path, help="the tune file (TOML)")
    p.add_argument("--out", type=Path, help="output directory (default out/tune/NAME)")
    add_executor_arguments(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from backend.batch.executor import Executor, ExecutorError
    from backend.batch.options import executor_config
    from backend.batch.spec import SpecError
    from backend.batch.tune import load_tune, params_toml, report, run_tune

    try:
        spec = load_tune(args.spec)
        config = replace(executor_config(args), force_ray=True)
        mode = config.mode
    except (SpecError, ExecutorError) as exc:
        raise UsageError(str(exc)) from exc
    out = args.out or Path("out/tune") / spec.name
    out.mkdir(parents=True, exist_ok=True)
    with Executor(config) as ex:
        print(f"{spec.name}: {spec.trials} trials, {mode}, {ex.cpus} CPU(s)", file=sys.stderr)
        result = run_tune(spec, out, ex)
    (out / "best.toml").write_text(params_toml(result))
    text = report(spec, result)
    (out / "report.md").write_text(text)
    print(text)
    print(f"parameters: {out / 'best.toml'}")
    return EXIT_OK
