"""Closed-loop navigator: global AGP replanning plus a local escape controller.

Each frame (paper, "Simulation Results of Local Escape Controllers", "Experimental
validation" and Algorithm 2):

1. *Targets.*  Operator waypoints and targets are visited in order; one is reached when the
   robot centre lies inside its arrival circle of radius γ.  After the last target the mode
   is ARRIVED (or the first target again with ``loop_targets``).  A moving target is
   followed by updating its position every frame (:meth:`Navigator.move_targets`).
2. *Zone test.*  The escape controller takes over when the robot centre m, or the arrow
   tip a = m + L_a·ĥ with L_a = v_m + v_c,max (the paper's one-frame forecast; ĥ is the
   last commanded heading), lies inside any safety zone.  The safety radius carries the
   buffer δ = v_m + v_c,max of the paper's simulation.  With ``wall_zones`` the image border
   counts as four zones (:meth:`NavObservation.with_walls`); with ``predict_frames`` k the
   obstacles are shown k frames ahead.
3. *ESCAPE.*  The controller steers (rule-based Case I/II, the DQN policy, anything that
   implements :class:`EscapeController`) until the zone test fails (plus
   ``handback_frames`` of hysteresis); then AGP takes back control.  A controller that
   holds, or returns no direction, means HOLD (:mod:`planners.navigation.handoff`).
4. *GLOBAL.*  The injected planner replans robot → remaining waypoints → current target
   (zones containing one of those points are shrunk, :mod:`planners.navigation.steering`; only
   zones within ``plan_window`` of the robot; last frame's plan is kept while the policy of
   :mod:`planners.navigation.replan` allows).  The robot steers at the first plan waypoint beyond
   γ.  If the plan fails, nothing is known to be safe and the navigator HOLDs (field off,
   f = 0).  Before a fresh plan the exact separation test (:mod:`planners.separation`)
   answers a blocked lumen INFEASIBLE without a search (:mod:`.global_plan`).  With
   ``frame_budget_ms`` B the planner's deadline falls :data:`PLAN_RESERVE_MS` before the end
   of B (at most a fifth of B): a planner sees the deadline only at its next checkpoint, and
   the veto runs after it, so the whole step stays within B.  A plan that arrives after the
   deadline is kept for the next frame but not acted on: HOLD this frame (a budgeted planner,
   AGP 2D or the exact one, stops at the deadline with TIMEOUT and HOLDs too).  A replan due
   only to the kept plan's age is a warm start (:mod:`planners.navigation.replan`).  Without
   a planner (``use_global=False``: local-only mode; the straight-line baseline when there is
   no controller either) the robot steers straight at the next waypoint or target.
5. *Veto* (``safety_filter``, not in the paper): the chosen heading is checked against a
   constant-velocity forecast and replaced by the closest safe one if it would collide
   within ``filter_horizon`` frames (:mod:`planners.navigation.veto`), shown only the
   obstacles that can come near enough to matter (:func:`veto_reach`).

Controller ``none`` (AGP only) never enters ESCAPE: zones that contain the robot are shrunk
and AGP keeps replanning from inside them (the paper's "AGP alone collides").
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from planners.escape.types import EscapeController, EscapeDecision
from planners.geometry import distances
from planners.navigation.global_plan import frame_plan, warm_up
from planners.navigation.handoff import (
    EscapeQuery,
    escape_decision,
    escape_motion,
    escape_query,
    motion_heading,
)
from planners.navigation.replan import PlanCache
from planners.navigation.steering import bearing, first_unreached, steer_point
from planners.navigation.types import Mode, NavConfig, NavDecision, NavObservation
from planners.navigation.veto import veto
from planners.types import Deadline, FloatArray, Plan, Planner, stopwatch

#: of a frame budget B [ms], PLAN_RESERVE_MS (at most 1 − PLAN_SHARE of B) is kept for what
#: follows the planner's deadline (its last phase before it next asks the deadline, the
#: collision veto), so that the whole step stays within B
PLAN_SHARE = 0.8
PLAN_RESERVE_MS = 3.0


def _planning_ms(budget: float) -> float:
    """The planner's share of a frame budget [ms] (:data:`PLAN_RESERVE_MS`)."""
    return max(budget - PLAN_RESERVE_MS, PLAN_SHARE * budget)


#: [px] obstacles whose forecast clearance stays above this cannot change the veto's answer:
#: it compares clearances with its margin (2 px) and caps them at its comfort (20 px)
VETO_REACH = 40.0


def veto_reach(obs: NavObservation, horizon: int) -> NDArray[np.bool_]:
    """Mask of the obstacles that may come within :data:`VETO_REACH` of the robot in the
    veto's forecast (:func:`planners.navigation.veto.forecast_clearance`), by a bound: the
    robot moves at most v_m per frame, obstacle i at most |v_i| (static ones count for one
    frame only), the box clip moves the robot by at most its distance outside the box, and a
    bounce at the border moves an obstacle by at most twice its distance outside the bounce
    box.  The veto decides the same with only these (its answer depends on a clearance only
    below its comfort cap), and it costs O(T · K · N) with N obstacles."""
    n = len(obs.radii)
    if n == 0:
        return np.zeros(0, dtype=bool)
    v = obs.velocities
    moving = np.any(v != 0.0, axis=1)
    frames = np.where(moving, float(horizon), 1.0)
    body = obs.contact_radii
    gap = distances(obs.centers, obs.robot) - body
    gap -= frames * (obs.robot_speed + np.hypot(v[:, 0], v[:, 1]))
    box = obs.box()
    if box is not None:
        lo, hi = box
        gap -= float(np.linalg.norm(np.clip(obs.robot, lo, hi) - obs.robot))
        r_phys = np.maximum(body - lo[0], 0.0)[:, None]
        c = obs.centers
        inside = np.clip(c, r_phys, (hi + lo)[None, :] - r_phys)
        ox, oy = c[:, 0] - inside[:, 0], c[:, 1] - inside[:, 1]
        gap -= np.where(moving, 2.0 * np.sqrt(ox * ox + oy * oy), 0.0)
        huge = 2.0 * r_phys[:, 0] >= float((hi + lo).min())  # no room to bounce: keep it
        gap[moving & huge] = -np.inf
    return np.asarray(gap < VETO_REACH)


def _points(points: Sequence[Sequence[float]] | FloatArray) -> FloatArray:
    return np.asarray(points, dtype=np.float64).reshape(-1, 2).copy()


class Navigator:
    """The per-frame state machine GLOBAL / ESCAPE / HOLD / ARRIVED (pure, no I/O)."""

    def __init__(
        self,
        planner: Planner | None,
        escape: EscapeController | None = None,
        config: NavConfig | None = None,
    ) -> None:
        self.config = config or NavConfig()
        self.planner = planner if self.config.use_global else None
        warm_up(self.planner)
        self.escape = escape
        self.targets = np.zeros((0, 2))
        self.waypoints = np.zeros((0, 2))
        self.reset()

    # -- operator actions ------------------------------------------------------------------

    def reset(self) -> None:
        """Forget progress (target index, passed waypoints, escape state)."""
        self.target_index = 0
        self.waypoint_index = 0
        self.heading: float | None = None  # last commanded rolling direction (arrow ĥ)
        self.escaping = False
        self._handback = 0
        self.mode = Mode.IDLE
        self.last_plan: Plan | None = None
        self.cache = PlanCache(self.config.replan)
        self._deadline: Deadline | None = None
        if self.escape is not None:
            self.escape.reset()

    def reconfigure(self, config: NavConfig) -> None:
        """New settings (e.g. paper mode, a frame budget); progress is kept, the plan cache
        restarts under the new replanning policy."""
        self.config = config
        self.cache = PlanCache(config.replan)

    def set_targets(self, targets: Sequence[Sequence[float]] | FloatArray) -> None:
        """New targets (visiting order) [px]; progress restarts at the first one."""
        self.targets = _points(targets)
        self.target_index = 0

    def move_targets(self, targets: Sequence[Sequence[float]] | FloatArray) -> None:
        """Update target positions (moving targets) without touching progress."""
        pts = _points(targets)
        if pts.shape != self.targets.shape:
            raise ValueError("move_targets needs one position per existing target")
        self.targets = pts

    def set_waypoints(self, waypoints: Sequence[Sequence[float]] | FloatArray) -> None:
        """Operator waypoints [px] visited in order before the current target."""
        self.waypoints = _points(waypoints)
        self.waypoint_index = 0

    @property
    def finished(self) -> bool:
        return len(self.targets) > 0 and self.target_index >= len(self.targets)

    @property
    def remaining_waypoints(self) -> FloatArray:
        return self.waypoints[self.waypoint_index :]

    # -- one frame -------------------------------------------------------------------------

    def step(self, obs: NavObservation) -> NavDecision:
        """Decide this frame's heading (or HOLD) from the observation."""
        cpu0 = time.thread_time()
        budget = self.config.frame_budget_ms
        self._deadline = None if budget is None else Deadline.after_ms(_planning_ms(budget), cpu0)
        decision = self._decide(obs)
        if self.config.safety_filter and decision.mode in (Mode.GLOBAL, Mode.ESCAPE, Mode.HOLD):
            decision = self._filtered(obs, decision)
        if decision.mode is Mode.HOLD and self.mode is not Mode.HOLD:
            reason = decision.plan.status if decision.plan else ""
            if decision.over_budget:
                msg = f"the plan came after the {budget:g} ms frame budget; field off"
            else:
                msg = f"nothing is safe ({reason or 'escape hold'}); field off"
            decision = replace(decision, events=(*decision.events, ("hold", msg)))
        self.mode = decision.mode
        return replace(decision, cpu_ms=(time.thread_time() - cpu0) * 1e3)

    def _filtered(self, obs: NavObservation, decision: NavDecision) -> NavDecision:
        """Apply the collision veto (:mod:`planners.navigation.veto`) to the proposed heading,
        shown only the obstacles that can matter to it (:func:`veto_reach`)."""
        near = veto_reach(obs, self.config.filter_horizon)
        heading, vetoed = veto(
            obs.robot,
            decision.heading,
            obs.robot_speed,
            obs.centers[near],
            obs.velocities[near],
            obs.contact_radii[near],
            horizon=self.config.filter_horizon,
            box=obs.box(),
        )
        if not vetoed:
            return decision
        mode: Mode
        if heading is not None:
            self.heading = heading
            mode = decision.mode if decision.mode is not Mode.HOLD else Mode.ESCAPE
        else:
            mode = Mode.HOLD
        return replace(decision, mode=mode, heading=heading, vetoed=True)

    def _decide(self, obs: NavObservation) -> NavDecision:
        if len(self.targets) == 0:
            return self._stop(Mode.IDLE, ())
        events = self._advance(obs.robot)
        if self.finished:
            return self._stop(Mode.ARRIVED, events)
        target = self.targets[self.target_index]
        with stopwatch() as elapsed:
            decision = self._escape_decision(obs, target)
        ms = elapsed()
        if decision is not None:
            return self._escape_step(obs, target, decision, ms, events)
        return self._global_step(obs, target, ms, events)

    def _stop(self, mode: Mode, events: tuple[tuple[str, str], ...]) -> NavDecision:
        target = self.targets[-1] if len(self.targets) else None
        return NavDecision(
            mode, None, None, target, self.target_index, self.last_plan, events=events
        )

    def _advance(self, robot: FloatArray) -> tuple[tuple[str, str], ...]:
        """Drop reached waypoints; advance past a reached target (one per frame)."""
        self.waypoint_index, self.target_index, events = self._progress(robot)
        return events

    def _progress(self, robot: FloatArray) -> tuple[int, int, tuple[tuple[str, str], ...]]:
        """(waypoint index, target index, events) once the robot at ``robot`` is accounted
        for (:meth:`_advance`, without changing anything)."""
        events: list[tuple[str, str]] = []
        gamma = self.config.arrival_radius
        waypoint, target = self.waypoint_index, self.target_index
        passed = first_unreached(self.waypoints[waypoint:], robot, gamma)
        if passed:
            waypoint += passed
            events.append(("waypoint_reached", f"waypoint {waypoint} reached"))
        if waypoint < len(self.waypoints) or target >= len(self.targets):
            return waypoint, target, tuple(events)
        if float(np.linalg.norm(self.targets[target] - robot)) <= gamma:
            events.append(("target_reached", f"target {target + 1} reached"))
            target += 1
            if target >= len(self.targets) and self.config.loop_targets:
                target = 0
            elif target >= len(self.targets):
                events.append(("targets_complete", "every target reached"))
        return waypoint, target, tuple(events)

    def escape_query(self, obs: NavObservation) -> EscapeQuery | None:
        """What the escape controller will be shown if :meth:`step` is taken on ``obs``
        (None: it will not be asked; AGP steers, the run is over, or there is none), without
        changing anything: a learner sees the controller's input before it acts
        (:mod:`backend.scenarios.nav_escape_env`)."""
        if self.escape is None or len(self.targets) == 0:
            return None
        _, index, _ = self._progress(obs.robot)
        if index >= len(self.targets):
            return None
        heading = motion_heading(self.heading, obs, self.targets[index])
        return escape_query(obs, heading, self.config, self.escaping, self._handback)

    def _escape_decision(self, obs: NavObservation, target: FloatArray) -> EscapeDecision | None:
        """The controller's decision when it steers this frame (:mod:`.handoff`), else None."""
        if self.escape is None:
            return None
        heading = motion_heading(self.heading, obs, target)
        decision, self._handback = escape_decision(
            self.escape, obs, heading, self.config, self.escaping, self._handback
        )
        return decision

    def _escape_step(
        self,
        obs: NavObservation,
        target: FloatArray,
        decision: EscapeDecision,
        ms: float,
        events: tuple[tuple[str, str], ...],
    ) -> NavDecision:
        if not self.escaping:
            events += (("escape_enter", "local escape controller took over"),)
        self.escaping = True
        heading, point = escape_motion(obs, decision)
        if heading is not None:
            self.heading = heading
        mode = Mode.HOLD if heading is None else Mode.ESCAPE
        return NavDecision(
            mode,
            heading,
            point,
            target,
            self.target_index,
            self.last_plan,
            decision.case,
            self._dist(obs, target),
            0.0,
            ms,
            events,
            q_values=decision.q_values,
            q_vetoed=decision.vetoed,
        )

    def _global_step(
        self,
        obs: NavObservation,
        target: FloatArray,
        escape_ms: float,
        events: tuple[tuple[str, str], ...],
    ) -> NavDecision:
        if self.escaping:
            events += (("escape_exit", "left every safety zone; AGP back in control"),)
            self.escaping = False
            if self.escape is not None:
                self.escape.reset()
        if self.planner is None:
            goal = self.remaining_waypoints[0] if len(self.remaining_waypoints) else target
            self.heading = bearing(obs.robot, goal)
            return NavDecision(
                Mode.GLOBAL,
                self.heading,
                goal,
                target,
                self.target_index,
                None,
                None,
                self._dist(obs, target),
                0.0,
                escape_ms,
                events,
            )
        with stopwatch() as elapsed:
            plan = self._replan(obs, target)
        ms = elapsed()
        late = self._deadline is not None and self._deadline.expired()
        if late and plan.ok:
            events += (("over_budget", f"planning took {ms:.1f} ms; plan kept, held a frame"),)
        mode, heading, point = Mode.HOLD, None, None
        if not (late or not plan.ok or len(plan.waypoints) == 0):
            point = steer_point(plan.waypoints, obs.robot, self.config.arrival_radius)
            mode, heading = Mode.GLOBAL, bearing(obs.robot, point)
            self.heading = heading
        return NavDecision(
            mode,
            heading,
            point,
            target,
            self.target_index,
            plan,
            None,
            self._dist(obs, target),
            ms,
            escape_ms,
            events,
            over_budget=late,
        )

    def _replan(self, obs: NavObservation, target: FloatArray) -> Plan:
        """This frame's plan (:mod:`planners.navigation.global_plan`)."""
        assert self.planner is not None
        via = self.remaining_waypoints
        plan = frame_plan(self.planner, self.cache, obs, target, via, self.config, self._deadline)
        self.last_plan = plan
        return plan

    @staticmethod
    def _dist(obs: NavObservation, target: FloatArray) -> float:
        return float(np.linalg.norm(target - obs.robot))
