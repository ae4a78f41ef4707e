"""Rule-based escape controller: Case I, Case II, no case, Δ-frame hold, precedence."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import ArrayLike

from planners.escape.rule import RuleEscapeController, arrow_tip, classify
from planners.escape.types import EscapeCase, EscapeDecision

M = np.array([100.0, 100.0])
STILL = np.zeros((1, 2))


def step(
    ctrl: RuleEscapeController,
    centres: ArrayLike,
    radii: ArrayLike,
    heading: float = 0.0,
    speed: float = 10.0,
    vel: ArrayLike | None = None,
) -> EscapeDecision:
    c = np.array(centres, float).reshape(-1, 2)
    v = np.zeros_like(c) if vel is None else np.array(vel, float)
    return ctrl.step(M, heading, speed, c, np.array(radii, float), v)


def test_case_i_reflects_arrow_tip_through_centre() -> None:
    # obstacle ahead (+x): m outside its zone, tip a = m + (v_m + v_c,max)·ĥ = m + (10+5)·x̂
    dec = step(RuleEscapeController(1), [[140.0, 100.0]], [30.0], vel=[[0.0, 5.0]])
    assert dec.case is EscapeCase.CASE_I
    assert dec.target is not None and dec.direction is not None
    np.testing.assert_allclose(dec.target, 2 * M - (M + [15.0, 0.0]))
    np.testing.assert_allclose(dec.direction, [-1.0, 0.0])


def test_arrow_length_uses_fastest_obstacle() -> None:
    # tip reaches x = 100 + 10 + 8 = 118 only thanks to the 8 px/frame obstacle
    centres = [[140.0, 100.0], [500.0, 500.0]]
    radii = [23.0, 10.0]
    slow = step(RuleEscapeController(1), centres, radii, vel=[[0, 0], [1, 0]])
    fast = step(RuleEscapeController(1), centres, radii, vel=[[0, 0], [8, 0]])
    assert slow.case is EscapeCase.NONE
    assert fast.case is EscapeCase.CASE_I


def test_case_ii_reflects_nearest_obstacle_centre() -> None:
    centres = [[130.0, 100.0], [100.0, 60.0]]  # both zones contain m; the first is nearer
    dec = step(RuleEscapeController(1), centres, [50.0, 45.0])
    assert dec.case is EscapeCase.CASE_II
    assert dec.target is not None
    np.testing.assert_allclose(dec.target, 2 * M - centres[0])


def test_case_ii_takes_precedence_over_case_i() -> None:
    dec = step(RuleEscapeController(1), [[100.0, 130.0]], [40.0], heading=math.pi / 2)
    assert dec.case is EscapeCase.CASE_II


def test_no_zone_follows_global_plan() -> None:
    ctrl = RuleEscapeController(3)
    dec = step(ctrl, [[400.0, 400.0]], [30.0])
    assert dec.case is EscapeCase.NONE and not dec.active and dec.target is None
    assert ctrl.case is EscapeCase.NONE


def test_target_is_held_for_delta_frames_then_reevaluated() -> None:
    ctrl = RuleEscapeController(hold_frames=3)
    first = step(ctrl, [[130.0, 100.0]], [50.0])
    assert first.case is EscapeCase.CASE_II and ctrl.case is EscapeCase.CASE_II
    # the obstacle vanishes: the held decision still applies for the remaining 2 frames
    assert step(ctrl, [[900.0, 900.0]], [10.0]) == first
    assert step(ctrl, [[900.0, 900.0]], [10.0]) == first
    assert step(ctrl, [[900.0, 900.0]], [10.0]).case is EscapeCase.NONE


def test_empty_scene() -> None:
    assert step(RuleEscapeController(), np.zeros((0, 2)), []).case is EscapeCase.NONE


@settings(max_examples=60, deadline=None)
@given(
    st.floats(-60, 60),
    st.floats(-60, 60),
    st.floats(10, 80),
    st.floats(0, 2 * math.pi),
)
def test_case_targets_point_away(dx: float, dy: float, r: float, heading: float) -> None:
    c = M + [dx, dy]
    case, target = classify(M, heading, 18.0, c[None, :], np.array([r]))
    if case is EscapeCase.CASE_II:
        # reflected centre: twice as far from the obstacle as m, on the far side
        assert np.isclose(np.linalg.norm(target - c), 2 * np.linalg.norm(M - c))
    elif case is EscapeCase.CASE_I:
        a = arrow_tip(M, heading, 18.0)
        np.testing.assert_allclose(target - M, M - a, atol=1e-9)
        assert np.linalg.norm(a - c) < r
    else:
        assert np.linalg.norm(M - c) >= r and target is None
