"""The replanning problem's geometry: the steering chord's slack for static zones (a known
answer and a property against the exact chord distance) and the window, which never drops a
static zone (a wall beyond it still closes the way, Fig. S5E)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from planners.navigation.steering import chord_slack, replanning_problem


def test_chord_slack_known_answer() -> None:
    # r = 30, γ = 40: √(900 + 1600) − 30 = 20 (a 3-4-5 triangle)
    assert chord_slack(np.array([30.0]), 40.0)[0] == pytest.approx(20.0)
    assert chord_slack(np.array([25.0]), 0.0)[0] == 0.0


@given(
    r=st.floats(1.0, 500.0),
    gamma=st.floats(0.5, 100.0),
    half=st.floats(0.0, 1.0),
    turn=st.floats(0.0, 2.0 * math.pi),
)
def test_a_chord_of_the_planned_circle_stays_out_of_the_zone(
    r: float, gamma: float, half: float, turn: float
) -> None:
    """Both ends of a chord of half-length ≤ γ on the circle of radius r + slack: every point
    of the chord is at least r from the centre."""
    rho = r + float(chord_slack(np.array([r]), gamma)[0])
    h = half * gamma  # the chord's half-length
    mid = math.sqrt(max(rho * rho - h * h, 0.0))  # its distance from the centre
    assert mid >= r * (1.0 - 1e-12)
    u = np.array([math.cos(turn), math.sin(turn)])
    a = mid * u + h * np.array([-u[1], u[0]])
    b = mid * u - h * np.array([-u[1], u[0]])
    t = np.linspace(0.0, 1.0, 101)[:, None]
    points = a[None, :] * (1.0 - t) + b[None, :] * t
    assert np.linalg.norm(points, axis=1).min() >= r * (1.0 - 1e-9)


def test_the_window_drops_far_moving_zones_and_keeps_every_static_one() -> None:
    robot, goal = np.array([0.0, 0.0]), np.array([2000.0, 0.0])
    centers = np.array([[300.0, 50.0], [1500.0, 0.0], [1500.0, 300.0]])
    radii = np.array([40.0, 40.0, 40.0])
    static = np.array([False, True, False])
    problem, true_radii = replanning_problem(
        robot, goal, np.zeros((0, 2)), centers, radii, None, 1e-3, 600.0, None, static
    )
    assert problem.centers.tolist() == [[300.0, 50.0], [1500.0, 0.0]]
    assert true_radii.tolist() == [40.0, 40.0]
    no_mask, _ = replanning_problem(robot, goal, np.zeros((0, 2)), centers, radii, None, 1e-3,
                                    600.0)  # fmt: skip
    assert no_mask.centers.tolist() == [[300.0, 50.0]]
