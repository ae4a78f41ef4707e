"""The OMPL peers of the planner benchmarks run for real (ompl is in the test extra)."""

import numpy as np

from benchmarks import _ompl3d, _ompl_peers
from planners.exact.optimal import plan_optimal
from planners.geometry import path_is_valid
from planners.types import Problem


def _wall_2d() -> Problem:
    centres = [[500.0, y] for y in range(150, 900, 100)]
    return Problem.create([100, 500], [900, 500], centres, [75.0] * len(centres), [1000, 1000])


def test_2d_peer_plans_a_valid_path_and_simplification_never_lengthens_it() -> None:
    problem = _wall_2d()
    raw, simplified = _ompl_peers.solve_peer(problem, "ompl-rrtconnect", seed=1)
    assert raw.exact and raw.valid and simplified.valid
    assert path_is_valid(raw.waypoints, problem) and path_is_valid(simplified.waypoints, problem)
    assert simplified.length <= raw.length + 1e-6
    assert simplified.length >= float(plan_optimal(problem).info["optimum"]) - 1e-6


def test_optimising_peer_honours_its_budget_and_reports_honestly() -> None:
    """A 50 ms wall-clock budget may end before RRT* finds a path on a busy machine, so the
    check is the contract, not luck: the call returns near its budget, and the result is either
    a valid path that clears every zone or a failure with no path."""
    problem = _wall_2d()
    raw, _ = _ompl_peers.solve_peer(problem, "ompl-rrtstar-0.05s", seed=0)
    assert raw.elapsed_ms < 50 + 2000  # the budget plus generous set-up time on a loaded CI box
    if raw.valid:
        assert path_is_valid(raw.waypoints, problem) and np.isfinite(raw.length)
    else:
        assert len(raw.waypoints) == 0 and raw.length == float("inf")


def test_3d_reference_clears_every_sphere() -> None:
    centres = np.array([[500.0, 500.0, 500.0], [300.0, 320.0, 280.0]])
    problem = Problem.create([10, 10, 10], [900, 900, 900], centres, [80.0, 60.0], [1000] * 3)
    ref = _ompl3d.solve_reference(problem, budget_s=0.3, seed=0)
    assert ref.valid and path_is_valid(ref.waypoints, problem)
    assert ref.length >= np.linalg.norm(problem.goal - problem.start)
