"""Entry point of ``parkour``: one argparse tree, one module per subcommand.

Every module ``backend/cli/*_cmd.py`` is a subcommand: it exposes ``register(subparsers)``,
which adds its parser and sets ``func(args) -> int``.  Modules are discovered in name order,
so adding a command never edits this file.  Heavy imports (torch, cv2, matplotlib) happen
inside ``func`` so that ``parkour plan`` starts fast.

NumPy's BLAS runs single-threaded unless ``OPENBLAS_NUM_THREADS`` says otherwise: the loop's
matrices are tiny, and BLAS worker threads only compete with the loop, camera and encoder
threads (on the 2-core reference machine this cuts the closed-loop planning p99 by ~15 %).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before anything imports numpy

import argparse  # noqa: E402
import importlib  # noqa: E402
import pkgutil  # noqa: E402
import sys  # noqa: E402
from collections.abc import Sequence  # noqa: E402

from backend.cli.errors import EXIT_USAGE, UsageError


def command_modules() -> list[str]:
    """Dotted names of all subcommand modules, sorted."""
    import backend.cli as package

    names = (m.name for m in pkgutil.iter_modules(package.__path__) if m.name.endswith("_cmd"))
    return [f"backend.cli.{name}" for name in sorted(names)]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="parkour", description="Vascular Parkour: autonomous microrobot navigation."
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in command_modules():
        importlib.import_module(name).register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        code: int = args.func(args)
    except UsageError as exc:
        print(f"parkour: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("parkour: interrupted", file=sys.stderr)
        return 130
    return code


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
