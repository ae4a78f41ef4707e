"""Stored reference plans: a planner must reproduce them (status, nodes, length to 1e-9).

Each ``reference_plans.json`` holds rows of ``scene``, ``status``, ``nodes`` and ``length``;
a row with a ``problem`` stores its scene, one without is the next of ``random_problems``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from planners.types import Plan, Problem
from tests.planners.scenes import random_problems

Case = tuple[dict[str, Any], Problem]


def load_rows(path: Path) -> list[dict[str, Any]]:
    rows: list[dict[str, Any]] = json.loads(path.read_text())["plans"]
    return rows


def cases(rows: list[dict[str, Any]]) -> list[Case]:
    """Each row with its problem: the stored ones first, then the drawn ones in order."""
    stored = [r for r in rows if "problem" in r]
    drawn = [r for r in rows if "problem" not in r]
    out = [(r, Problem.create(**r["problem"])) for r in stored]
    return out + list(zip(drawn, random_problems(len(drawn), 15), strict=True))


def families(found: list[Case]) -> set[str]:
    return {row["scene"].split("/")[0] for row, _ in found}


def assert_same_plan(plan: Plan, row: dict[str, Any]) -> None:
    assert str(plan.status) == row["status"], row["scene"]
    np.testing.assert_allclose(plan.nodes, np.array(row["nodes"]).reshape(-1, 2), atol=1e-9)
    if row["length"] is not None:
        assert abs(plan.length - row["length"]) <= 1e-9 * max(1.0, row["length"])
