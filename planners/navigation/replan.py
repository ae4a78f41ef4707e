"""Replanning policy: when may the navigator keep last frame's global plan?

The paper replans on every frame ("AGP updated the path every frame"), which is
``replan_every=1`` here.  By default a plan is kept for up to ``replan_every`` frames while

* it was valid, ends at the current target (a moving target has not moved by more than
  ``target_slack`` [px]) and the operator waypoints are unchanged;
* the robot is still on it (within ``track_slack`` [px] of one of its waypoints);
* the stretch the robot will cover next (``horizon`` [px] of path ahead) still clears every
  *current* safety zone, by the exact segment test.

A failed plan (no path: the navigator holds) is kept for up to ``failed_hold`` frames, so a
blocked scene is re-planned five times a second rather than on every frame; the robot holds
meanwhile, exactly as a fresh failure would make it.

Warm start.  When a plan is replanned only because of its age (it is still valid by the
rules above: :meth:`PlanCache.lookup`'s fallback), the fresh plan gets at most ``warm_ms`` of the
frame's CPU budget; if it runs out (TIMEOUT), the valid plan is kept and the replan retried
``warm_retry`` frames later.  So a routine replan never costs a frame more than ``warm_ms``
of planning, and the robot keeps a valid plan instead of holding.  Without a frame budget
(the paper's setting) nothing changes.

A kept plan is trimmed to start at the robot.  This changes nothing a fresh plan would make
unsafe in that horizon; it cuts the per-frame planning time (AGP's repair steps cost tens of
ms on crowded frames) and it keeps the route from flickering between homotopy classes.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from planners.geometry import CLEARANCE_TOL, distances, polyline_length, segment_clearances
from planners.types import FloatArray, Plan


@dataclass(frozen=True, slots=True)
class ReplanPolicy:
    """``replan_every`` and ``failed_hold`` [frames] (1 = every frame, as in the paper);
    slacks and horizon [px].  With ``slack`` > 0 each zone is planned larger than it is by
    its own speed [px/frame], at most ``slack`` (static zones not at all), and a kept plan is
    checked against the true zones, so a plan (tangent to its zones) survives about a frame
    of obstacle motion.  Off by default: on Fig. 6A (100 seeds) slack 8 px raised AGP + rule
    from 96 to 97–98 % collision-free but lowered AGP + RL from 99 to 95 %, and it closes
    narrow lumens in the vascular phantom.  ``warm_ms`` [ms of CPU] (None: off) and
    ``warm_retry`` [frames]: the warm start of the module docstring."""

    replan_every: int = 10
    failed_hold: int = 5
    slack: float = 0.0
    horizon: float = 400.0
    track_slack: float = 30.0
    target_slack: float = 5.0
    warm_ms: float | None = 3.0
    warm_retry: int = 3


class PlanCache:
    """Last frame's plan plus what it was planned for."""

    def __init__(self, policy: ReplanPolicy | None = None) -> None:
        self.policy = policy or ReplanPolicy()
        self.clear()

    def clear(self) -> None:
        self.plan: Plan | None = None
        self.goal: FloatArray | None = None
        self.via_count = -1
        self.age = 0

    def store(self, plan: Plan, goal: FloatArray, via_count: int) -> None:
        self.plan, self.goal, self.via_count, self.age = plan, goal, via_count, 0

    def lookup(
        self,
        robot: FloatArray,
        goal: FloatArray,
        via_count: int,
        centers: FloatArray,
        radii: FloatArray,
        *,
        incumbent: bool = False,
    ) -> tuple[Plan | None, Plan | None]:
        """(kept, fallback).  ``kept``: the kept plan trimmed to start at the robot, or None
        when a replan is due.  ``fallback`` (only with ``incumbent``, when a replan is due):
        the kept plan trimmed to start at the robot while it would be kept but for its age
        (the robot on it, its horizon clear of every current zone, the same goal), else None;
        the fallback of a warm start that runs out of its budget.  The horizon test, the
        costly part, runs at most once per call."""
        p = self.policy
        plan = self.plan
        if plan is None or not self._same_goal(goal, via_count):
            return None, None
        due = self.age + 1 >= p.replan_every
        if not plan.ok or len(plan.waypoints) == 0:  # still blocked: hold a while longer
            if due or self.age + 1 >= p.failed_hold:
                return None, None
            self.age += 1
            return plan, None
        if due and not incumbent:
            return None, None
        rest = self._still_valid(robot, centers, radii)
        if not due and rest is not None:
            self.age += 1
            return rest, None
        return None, rest if incumbent else None

    def retry_later(self, incumbent: Plan) -> None:
        """Keep ``incumbent`` (a routine replan ran out of time) and replan again
        ``policy.warm_retry`` frames later (while it stays valid)."""
        self.plan = incumbent
        self.age = max(self.policy.replan_every - 1 - self.policy.warm_retry, 0)

    def _same_goal(self, goal: FloatArray, via_count: int) -> bool:
        if self.goal is None or via_count != self.via_count:
            return False
        return bool(np.linalg.norm(goal - self.goal) <= self.policy.target_slack)

    def _still_valid(
        self, robot: FloatArray, centers: FloatArray, radii: FloatArray
    ) -> Plan | None:
        """The kept (valid) plan from the robot on, if the robot is on it and the next
        ``horizon`` px clear every zone."""
        p, plan = self.policy, self.plan
        assert plan is not None
        w = plan.waypoints
        d = distances(w, robot)
        j = int(np.argmin(d))
        if d[j] > p.track_slack:
            return None
        rest = np.vstack([robot[None, :], w[j + 1 :]]) if j + 1 < len(w) else w[-1:]
        if not _horizon_clear(rest, centers, radii, p.horizon):
            return None
        return replace(plan, waypoints=rest, length=polyline_length(rest), elapsed_ms=0.0)


def _horizon_clear(
    path: FloatArray, centers: FloatArray, radii: FloatArray, horizon: float
) -> bool:
    """Does the first ``horizon`` px of ``path`` clear every zone?"""
    if len(path) < 2 or len(centers) == 0:
        return True
    dx, dy = path[1:, 0] - path[:-1, 0], path[1:, 1] - path[:-1, 1]
    seg = np.sqrt(dx * dx + dy * dy)
    n = int(np.searchsorted(np.cumsum(seg), horizon)) + 2
    return bool(segment_clearances(path[:n], centers, radii).min() >= -CLEARANCE_TOL)
