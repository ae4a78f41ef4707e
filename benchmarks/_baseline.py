"""An older commit's planners, importable beside today's in one process (never committed).

``git archive REV planners`` is unpacked into a temporary directory as the package
``planners_REV`` (its ``planners.`` imports rewritten), so a benchmark can time the old and
the new code in the same run, interleaved on the same scenes.
"""

from __future__ import annotations

import atexit
import importlib
import io
import re
import shutil
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path
from typing import Any

_ROOT = Path(__file__).resolve().parents[1]


class Baseline:
    """The planners of commit ``rev``: ``plan(name, problem)`` with today's Problem."""

    def __init__(self, rev: str) -> None:
        self.rev = rev
        self.package = f"planners_{re.sub(r'[^0-9A-Za-z]', '_', rev)}"
        where = tempfile.mkdtemp(prefix="parkour-baseline-")
        atexit.register(shutil.rmtree, where, True)
        _unpack(rev, Path(where), self.package)
        sys.path.insert(0, where)
        self._types = importlib.import_module(f"{self.package}.types")
        self._registry = importlib.import_module(f"{self.package}.registry")
        self._planners: dict[str, Any] = {}

    def planner(self, name: str) -> Any:
        if name not in self._planners:
            self._planners[name] = self._registry.make_planner(name)
        return self._planners[name]

    def has(self, name: str) -> bool:
        """Does commit ``rev`` register a planner called ``name``?"""
        return name in self._registry.PLANNERS

    def plan(self, name: str, problem: Any) -> Any:
        """Plan ``problem`` (today's :class:`planners.types.Problem`) with the old planner."""
        old = self._types.Problem.create(
            problem.start, problem.goal, problem.centers, problem.radii, problem.bounds
        )
        return self.planner(name).plan(old)


def _unpack(rev: str, into: Path, package: str) -> None:
    blob = subprocess.run(
        ["git", "-C", str(_ROOT), "archive", rev, "planners"], check=True, capture_output=True
    ).stdout
    with tarfile.open(fileobj=io.BytesIO(blob)) as tar:
        for member in tar.getmembers():
            if not (member.isfile() and member.name.endswith(".py")):
                continue
            source = tar.extractfile(member)
            assert source is not None
            text = re.sub(r"\bplanners\.", f"{package}.", source.read().decode())
            target = into / package / Path(member.name).relative_to("planners")
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_text(text)
