"""The exact planner plans exactly what it planned before the issue-15 speed-ups.

``reference_plans.json`` holds the statuses and nodes that the planners of commit ae8b39c
gave on 15 generated scenes of ``parkour bench scaling`` at n = 60 (every family: uniform,
clustered, chains, corridor, grid cells; the problems are stored with them, since tests do
not import ``benchmarks``) and on 40 property scenes (``tests.planners.scenes``).  A speed-up
must reproduce them up to float rounding.
"""

from __future__ import annotations

import json
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from planners.exact.optimal import plan_optimal
from planners.types import Problem
from tests.planners.scenes import random_problems

REFERENCE = json.loads((Path(__file__).parent / "reference_plans.json").read_text())


@cache
def reference_cases() -> list[tuple[dict[str, Any], Problem]]:
    rows = REFERENCE["plans"]
    stored = [r for r in rows if "problem" in r]
    drawn = [r for r in rows if "problem" not in r]
    cases = [(r, Problem.create(**r["problem"])) for r in stored]
    return cases + list(zip(drawn, random_problems(len(drawn), 15), strict=True))


def test_reference_covers_generated_and_property_scenes() -> None:
    cases = reference_cases()
    families = {row["scene"].split("/")[0] for row, _ in cases}
    assert families == {"uniform", "clustered", "chains", "corridor", "cells", "property"}
    assert sum(row["status"] == "exact" and len(row["nodes"]) > 2 for row, _ in cases) >= 30


@pytest.mark.parametrize("index", range(len(REFERENCE["plans"])))
def test_same_plan_as_before_the_speed_ups(index: int) -> None:
    row, problem = reference_cases()[index]
    plan = plan_optimal(problem)
    assert str(plan.status) == row["status"], row["scene"]
    np.testing.assert_allclose(plan.nodes, np.array(row["nodes"]).reshape(-1, 2), atol=1e-9)
    if row["length"] is not None:
        assert abs(plan.length - row["length"]) <= 1e-9 * max(1.0, row["length"])
