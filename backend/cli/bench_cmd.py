"""``parkour bench NAME``: benchmarks that print their figures (never timed unit tests).

Every public module ``benchmarks/NAME.py`` that defines ``HELP`` (one line) is one benchmark,
with ``add_arguments(parser)`` and ``run(args) -> int``; it keeps heavy imports inside ``run``.
Modules are discovered in name order, so adding a benchmark never edits this file.  The
benchmarks live in the source checkout, not in the wheel: ``make`` puts the checkout on the
venv's path, and elsewhere ``parkour bench`` says so.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
from typing import Any


def bench_modules() -> list[str]:
    """Short names of all benchmark modules, sorted (empty outside a source checkout)."""
    try:
        import benchmarks as package
    except ImportError:
        return []
    names = (m.name for m in pkgutil.iter_modules(package.__path__) if not m.name.startswith("_"))
    return sorted(n for n in names if hasattr(importlib.import_module(f"benchmarks.{n}"), "HELP"))


def register(sub: Any) -> None:
    parser = sub.add_parser("bench", help="run a benchmark and print its figures")
    names = bench_modules()
    if not names:
        parser.set_defaults(func=_no_checkout)
        return
    benches = parser.add_subparsers(dest="bench", required=True, metavar="NAME")
    for name in names:
        module = importlib.import_module(f"benchmarks.{name}")
        p = benches.add_parser(name.replace("_", "-"), help=module.HELP)
        module.add_arguments(p)
        p.set_defaults(func=_run, bench_module=module.__name__)


def _no_checkout(args: argparse.Namespace) -> int:
    raise SystemExit(
        "parkour bench: the benchmarks are not installed; run it from a source checkout set up by "
        "`make` (they live in benchmarks/, outside the wheel)"
    )


def _run(args: argparse.Namespace) -> int:
    code: int = importlib.import_module(args.bench_module).run(args)
    return code
