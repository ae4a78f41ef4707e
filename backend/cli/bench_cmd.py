"""``parkour bench NAME``: benchmarks that print their figures (never timed unit tests).

Every module ``backend/bench/NAME.py`` is one benchmark.  It defines ``HELP`` (one line),
``add_arguments(parser)`` and ``run(args) -> int``, and keeps heavy imports inside ``run``.
Modules are discovered in name order, so adding a benchmark never edits this file.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
from typing import Any


def bench_modules() -> list[str]:
    """Short names of all benchmark modules, sorted."""
    import backend.bench as package

    return sorted(
        m.name for m in pkgutil.iter_modules(package.__path__) if not m.name.startswith("_")
    )


def register(sub: Any) -> None:
    parser = sub.add_parser("bench", help="run a benchmark and print its figures")
    benches = parser.add_subparsers(dest="bench", required=True, metavar="NAME")
    for name in bench_modules():
        module = importlib.import_module(f"backend.bench.{name}")
        p = benches.add_parser(name.replace("_", "-"), help=module.HELP)
        module.add_arguments(p)
        p.set_defaults(func=_run, bench_module=module.__name__)


def _run(args: argparse.Namespace) -> int:
    code: int = importlib.import_module(args.bench_module).run(args)
    return code
