"""AGP 2D plans exactly what it planned before the issue-15 speed-ups.

``reference_plans.json`` holds the statuses and nodes that the planners of commit ae8b39c
gave on 25 generated scenes of ``parkour bench scaling`` at n = 60 (every family: uniform,
clustered, chains, corridor, grid cells; the problems are stored with them, since tests do
not import ``benchmarks``) and on 120 property scenes (``tests.planners.scenes``).  A speed-up
must reproduce them up to float rounding.  They are plans of the ``faithful`` mode (Algorithm 3
as written); the ``short`` default deviates on purpose (``tests/planners/agp/test_agp2d.py``).
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

import pytest

from planners.agp.agp2d import Mode, plan_agp
from tests.planners.reference_plans import Case, assert_same_plan, cases, families, load_rows

ROWS = load_rows(Path(__file__).parent / "reference_plans.json")


@cache
def reference_cases() -> list[Case]:
    return cases(ROWS)


def test_reference_covers_generated_and_property_scenes() -> None:
    found = reference_cases()
    assert families(found) == {"uniform", "clustered", "chains", "corridor", "cells", "property"}
    statuses = {row["status"] for row, _ in found}
    assert {"exact", "repaired"} <= statuses  # the repairs are covered too


@pytest.mark.parametrize("index", range(len(ROWS)))
def test_same_plan_as_before_the_speed_ups(index: int) -> None:
    row, problem = reference_cases()[index]
    assert_same_plan(plan_agp(problem, mode=Mode.FAITHFUL), row)
