"""The executor's command-line switches, shared by every batch command (``--workers``,
``--address``, ``--ray-temp-dir``), and their translation to an :class:`ExecutorConfig`."""

from __future__ import annotations

import argparse
from typing import Any

from backend.batch.executor import ExecutorConfig


def add_executor_arguments(parser: Any, default_workers: int | None = None) -> None:
    """Add the executor's switches to ``parser``."""
    group = parser.add_argument_group("execution (Ray)")
    group.add_argument(
        "--workers",
        type=_positive,
        default=default_workers,
        metavar="N",
        help="1 = in-process, no Ray; N > 1 = a local Ray with N CPUs "
        "(default: every CPU, or the cluster's with --address)",
    )
    group.add_argument(
        "--address",
        default=None,
        metavar="ADDR",
        help="join a running Ray cluster (auto, HOST:PORT or ray://HOST:10001; "
        "default: $RAY_ADDRESS if set)",
    )
    group.add_argument(
        "--ray-temp-dir", default=None, metavar="DIR", help="the local Ray's session directory"
    )


def executor_config(args: argparse.Namespace) -> ExecutorConfig:
    return ExecutorConfig(workers=args.workers, address=args.address, temp_dir=args.ray_temp_dir)


def _positive(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {text}")
    return value
