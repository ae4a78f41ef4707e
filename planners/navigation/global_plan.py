"""The GLOBAL stage's plan for one frame: reuse last frame's plan, else a fresh one.

The replanning problem runs robot → remaining operator waypoints → current target around
the observed zones (:func:`planners.navigation.steering.replanning_problem`: contained points
shrink their zones, only moving zones within ``plan_window`` and every static one, each
moving zone grown by its speed up to ``ReplanPolicy.slack``, each static one by the steering
chord's cut, :func:`planners.navigation.steering.chord_slack`).  Last frame's plan is kept
while :mod:`planners.navigation.replan` allows.  A fresh plan is answered INFEASIBLE without
a search when the exact separation test
(:mod:`planners.separation`) proves the robot cut off from a goal; otherwise the planner runs,
stopped at the frame's :class:`planners.types.Deadline` when it is a
:class:`planners.types.BudgetedPlanner` (TIMEOUT).  A TIMEOUT is not stored (the next frame
tries again); any other answer, a failure included, is kept under the replanning policy.  A
replan due only to the kept plan's age is a warm start (:mod:`planners.navigation.replan`): it
gets ``ReplanPolicy.warm_ms`` of the budget, and on TIMEOUT the still valid plan is used.
"""

from __future__ import annotations

import gc
from dataclasses import replace
from typing import cast

import numpy as np

from planners.exact.optimal import load_kernel
from planners.navigation.replan import PlanCache
from planners.navigation.steering import chord_slack, replanning_problem
from planners.navigation.types import NavConfig, NavObservation
from planners.navigation.veto import load_kernel as load_veto
from planners.separation import blocked_leg
from planners.types import (
    BudgetedPlanner,
    Deadline,
    FloatArray,
    Plan,
    Planner,
    PlanStatus,
    Problem,
    failed_plan,
    stopwatch,
)


def warm_up(planner: Planner | None) -> None:
    """Keep one-off costs out of every frame's CPU budget: load the compiled code a frame may
    reach (the exact planner's graph tests, which AGP's repairs call, the separation test and
    the veto's forecast), then collect and
    freeze the heap (``gc.freeze``).  A full collection of the cyclic garbage collector walks
    every tracked object, ≈ 150 000 once numpy, scipy and Numba are loaded: 70–85 ms of CPU,
    which lands in whatever frame allocates when it fires (one frame of 78 ms in 100 Fig. 6A
    runs).  Frozen objects are never walked again; only cyclic garbage made before the freeze
    and freed after it would stay, so the heap is collected first."""
    if planner is not None:
        load_kernel()
    load_veto()
    gc.collect()
    gc.freeze()


def frame_plan(
    planner: Planner,
    cache: PlanCache,
    obs: NavObservation,
    target: FloatArray,
    via: FloatArray,
    config: NavConfig,
    deadline: Deadline | None,
) -> Plan:
    """Last frame's plan if the replanning policy keeps it, else a fresh plan (stored)."""
    # each moving zone is planned a frame of its motion larger (at most ReplanPolicy.slack),
    # each static one by the steering chord's cut (chord_slack), and every static one is
    # planned around, whatever the window
    speed = np.hypot(obs.velocities[:, 0], obs.velocities[:, 1])
    static = speed == 0.0
    slack = np.where(static, chord_slack(obs.radii, config.arrival_radius),
                     np.minimum(speed, cache.policy.slack))  # fmt: skip
    problem, true_radii = replanning_problem(
        obs.robot,
        target,
        via,
        obs.centers,
        obs.radii,
        obs.bounds,
        config.clamp_margin,
        config.plan_window,
        slack,
        static,
    )
    # checked against the true zones (shrunk where they contain the robot), so a robot
    # on a zone boundary does not throw away a valid plan every frame
    warm = cache.policy.warm_ms
    kept, fallback = cache.lookup(
        obs.robot,
        target,
        len(via),
        problem.centers,
        true_radii,
        incumbent=deadline is not None and warm is not None,
    )
    if kept is not None:
        return kept
    if fallback is not None and deadline is not None and warm is not None:
        # a warm start: the budget's first warm_ms
        deadline = min(deadline, Deadline.after_ms(warm), key=lambda d: d.at)
    plan = fresh_plan(planner, problem, config.infeasibility_test, deadline)
    if plan.status is PlanStatus.TIMEOUT and fallback is not None:
        cache.retry_later(fallback)  # a routine replan ran out of time: the kept plan holds
        return replace(fallback, info={**fallback.info, "warm": "kept"})
    if plan.status is PlanStatus.TIMEOUT:
        cache.clear()  # not known to be blocked: try again next frame
    else:
        cache.store(plan, target.copy(), len(via))
    return plan


def fresh_plan(
    planner: Planner, problem: Problem, separation: bool, deadline: Deadline | None
) -> Plan:
    """INFEASIBLE when zones provably separate the robot from a goal (with ``separation``),
    else the planner's answer (stopped at ``deadline`` when it takes one)."""
    if separation:
        with stopwatch() as elapsed:
            leg = blocked_leg(problem)
        if leg is not None:
            plan = failed_plan(planner.name, problem, PlanStatus.INFEASIBLE, elapsed())
            return replace(plan, info={"leg": leg})
    if deadline is not None and _budgeted(planner):
        return cast(BudgetedPlanner, planner).plan_until(problem, deadline)
    return planner.plan(problem)


_BUDGETED: dict[type, bool] = {}


def _budgeted(planner: Planner) -> bool:
    """Does ``planner`` take a deadline?  A protocol check walks the protocol's members
    (≈ 25 µs a frame); its answer depends on the planner's class, so it is asked once per
    class."""
    kind = type(planner)
    known = _BUDGETED.get(kind)
    if known is None:
        known = _BUDGETED[kind] = isinstance(planner, BudgetedPlanner)
    return known
