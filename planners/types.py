"""Shared planning problem and result types.

Every planner (AGP 2D/3D, the exact-optimal reference, WA*, PSO, RRT) takes a
:class:`Problem` and returns a :class:`Plan`, so benchmarks and the navigator
treat them alike.  Coordinates are image pixels [px], x right, y down.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from enum import StrEnum
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


class PlanStatus(StrEnum):
    """Outcome of one planning call (cf. OMPL's PlannerStatus)."""

    EXACT = "exact"  # the construction is valid as it stands
    REPAIRED = "repaired"  # valid after a repair step
    FAILED = "failed"  # no valid path was found
    START_IN_COLLISION = "start_in_collision"
    GOAL_IN_COLLISION = "goal_in_collision"
    WAYPOINT_IN_COLLISION = "waypoint_in_collision"  # info["waypoint_index"]: which one (0-based)
    INFEASIBLE = "infeasible"  # proved: no path exists (not merely none found)
    TIMEOUT = "timeout"  # the deadline passed before a valid path was found

    @property
    def ok(self) -> bool:
        return self in (PlanStatus.EXACT, PlanStatus.REPAIRED)


@dataclass(frozen=True, slots=True)
class Problem:
    """A planning query: start, goal and circular (2D) or spherical (3D) safety zones.

    ``radii`` are *safety* radii [px]: physical radius + robot radius R + inflation.
    ``bounds`` is the (width, height[, depth]) of the workspace [px], or None for unbounded.
    ``via`` are operator waypoints visited in order between start and goal.
    """

    start: FloatArray
    goal: FloatArray
    centers: FloatArray
    radii: FloatArray
    bounds: FloatArray | None = None
    via: FloatArray = field(default_factory=lambda: np.zeros((0, 2)))

    def __post_init__(self) -> None:
        dim = self.start.shape[0]
        if self.goal.shape != (dim,) or dim not in (2, 3):
            raise ValueError("start and goal must be points of the same dimension (2 or 3)")
        if self.centers.shape != (self.radii.shape[0], dim):
            raise ValueError("centers must be (N, dim) with one radius per centre")

    @property
    def dim(self) -> int:
        return int(self.start.shape[0])

    @classmethod
    def create(
        cls,
        start: object,
        goal: object,
        centers: object = (),
        radii: object = (),
        bounds: object | None = None,
        via: object = (),
    ) -> Problem:
        """Build a problem from array-likes, copying to contiguous float64 arrays."""
        s = np.asarray(start, dtype=np.float64).reshape(-1)
        dim = s.shape[0]
        c = np.asarray(centers, dtype=np.float64).reshape(-1, dim)
        r = np.asarray(radii, dtype=np.float64).reshape(-1)
        v = np.asarray(via, dtype=np.float64).reshape(-1, dim)
        b = None if bounds is None else np.asarray(bounds, dtype=np.float64).reshape(-1)
        return cls(s, np.asarray(goal, dtype=np.float64).reshape(-1), c, r, b, v)

    def with_radii(self, radii: FloatArray) -> Problem:
        return replace(self, radii=radii)


@dataclass(frozen=True, slots=True)
class Plan:
    """A planner's result.

    ``nodes`` are the primary nodes V (K, dim) and ``waypoints`` the dense path W (J, dim),
    both starting at S and ending at E when ``status.ok``.  ``length`` is the polyline
    length of ``waypoints`` [px]; ``elapsed_ms`` is wall time [ms].
    """

    planner: str
    status: PlanStatus
    nodes: FloatArray
    waypoints: FloatArray
    length: float
    elapsed_ms: float
    info: dict[str, float | int | str] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.status.ok

    def to_json(self) -> dict[str, object]:
        """The ``parkour plan`` output object (ARCHITECTURE.md contract)."""
        return {
            "planner": self.planner,
            "status": str(self.status),
            "length": float(self.length) if np.isfinite(self.length) else None,
            "elapsed_ms": float(self.elapsed_ms),
            "nodes": self.nodes.tolist(),
            "waypoints": self.waypoints.tolist(),
        }


@runtime_checkable
class Planner(Protocol):
    """Anything that turns a :class:`Problem` into a :class:`Plan`."""

    @property
    def name(self) -> str: ...

    def plan(self, problem: Problem) -> Plan: ...


@runtime_checkable
class TerminationCondition(Protocol):
    """When a planner must give up (cf. OMPL's ``PlannerTerminationCondition``): planners ask
    ``expired()`` at their natural checkpoints and answer TIMEOUT once it is True."""

    def expired(self) -> bool: ...


@dataclass(frozen=True, slots=True)
class Deadline:
    """A planner termination condition (cf. OMPL's ``timedPlannerTerminationCondition``):
    the moment ``at`` [s] on ``clock``, by default the calling thread's CPU clock
    (``time.thread_time``), so other processes competing for the cores do not eat the
    budget.  Tests pass a fake clock."""

    at: float
    clock: Callable[[], float] = field(default=time.thread_time, compare=False, repr=False)

    @classmethod
    def after_ms(cls, ms: float, start: float | None = None) -> Deadline:
        """``ms`` [ms] of thread CPU time from ``start`` [s] (default: now)."""
        return cls((time.thread_time() if start is None else start) + ms * 1e-3)

    def remaining_ms(self) -> float:
        return (self.at - self.clock()) * 1e3

    def expired(self) -> bool:
        return self.clock() >= self.at


@runtime_checkable
class BudgetedPlanner(Protocol):
    """A planner that stops when a :class:`TerminationCondition` (usually a
    :class:`Deadline`) expires, with status TIMEOUT and never a partial path (the navigator
    calls ``plan_until`` when a planner has it, else ``plan`` and checks the clock after)."""

    @property
    def name(self) -> str: ...

    def plan_until(self, problem: Problem, deadline: TerminationCondition) -> Plan: ...


def failed_plan(name: str, problem: Problem, status: PlanStatus, elapsed_ms: float) -> Plan:
    """A plan carrying no path; ``nodes`` holds only the start."""
    empty = np.zeros((0, problem.dim))
    return Plan(name, status, problem.start[None, :].copy(), empty, float("inf"), elapsed_ms)


@contextmanager
def stopwatch() -> Iterator[Callable[[], float]]:
    """Context manager yielding a callable that returns elapsed milliseconds [ms]."""
    t0 = time.perf_counter()
    yield lambda: (time.perf_counter() - t0) * 1e3
