"""Rotating-field synthesis (eq:B_original): constant |B|, B ⟂ n̂, planar rolling."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from hardware.magnetics.field import (
    alpha_for_heading,
    command_field,
    peak_axis_field,
    planar_roll,
    rotating_field,
    rotation_axis,
)
from hardware.protocols import FieldCommand

angles = st.floats(-2 * math.pi, 2 * math.pi, allow_nan=False)
T = np.linspace(0.0, 0.2, 401)


@settings(max_examples=60, deadline=None)
@given(alpha=angles, beta=angles, f=st.floats(0.1, 100.0), b0=st.floats(0.01, 20.0))
def test_magnitude_is_constant_and_field_is_orthogonal_to_axis(
    alpha: float, beta: float, f: float, b0: float
) -> None:
    b = rotating_field(T, alpha, beta, 2 * math.pi * f, b0)
    assert b.shape == (T.size, 3)
    np.testing.assert_allclose(np.linalg.norm(b, axis=1), b0, rtol=1e-12)
    np.testing.assert_allclose(b @ rotation_axis(alpha, beta), 0.0, atol=1e-12 * b0)


def test_paper_example_components() -> None:
    """α = 35°, β = 25°: B_z ∝ sinβ cos ωt, B_x/B_y quadrature mixtures (Fig. S-control B)."""
    a, b = math.radians(35), math.radians(25)
    field = rotating_field([0.0, 0.25], a, b, 2 * math.pi, 1.0)
    np.testing.assert_allclose(
        field[0], [-math.cos(b) * math.cos(a), -math.cos(b) * math.sin(a), math.sin(b)]
    )
    np.testing.assert_allclose(field[1], [math.sin(a), -math.cos(a), 0.0], atol=1e-15)


def test_rotation_is_right_handed_about_the_axis() -> None:
    a, b = 0.7, 1.1
    b0, b1 = rotating_field([0.0, 1e-4], a, b, 2 * math.pi * 10, 1.0)
    assert np.dot(np.cross(b0, b1 - b0), rotation_axis(a, b)) > 0


@settings(max_examples=40, deadline=None)
@given(heading=angles, f=st.floats(1.0, 60.0), b0=st.floats(0.1, 5.0))
def test_planar_roll_matches_algorithm_5(heading: float, f: float, b0: float) -> None:
    cmd = planar_roll(heading, f, b0)
    assert cmd.beta == math.pi / 2
    assert math.isclose(math.cos(cmd.alpha), math.cos(heading + math.pi / 2), abs_tol=1e-12)
    assert math.isclose(math.sin(cmd.alpha), math.sin(heading + math.pi / 2), abs_tol=1e-12)
    t = np.linspace(0, 1 / f, 50)
    field = command_field(cmd, t)
    wt = 2 * math.pi * f * t
    expected = b0 * np.stack(
        [math.sin(cmd.alpha) * np.sin(wt), -math.cos(cmd.alpha) * np.sin(wt), np.cos(wt)], -1
    )
    np.testing.assert_allclose(field, expected, atol=1e-12)
    # The axis lies in the plane, perpendicular to the heading: the robot rolls along θ.
    n = rotation_axis(cmd.alpha, cmd.beta)
    assert abs(n[2]) < 1e-12
    assert abs(n[0] * math.cos(heading) + n[1] * math.sin(heading)) < 1e-12


def test_alpha_for_heading_wraps() -> None:
    assert math.isclose(alpha_for_heading(0.0), math.pi / 2)
    assert -math.pi <= alpha_for_heading(3.0) <= math.pi


def test_uniform_offset_and_peak_axis_field() -> None:
    cmd = FieldCommand(0.3, 1.0, 5.0, 2.0, uniform=(0.5, -0.25, 0.0))
    t = np.linspace(0, 0.2, 2001)
    field = command_field(cmd, t)
    np.testing.assert_allclose(field.mean(axis=0), [0.5, -0.25, 0.0], atol=1e-3)
    peak = peak_axis_field(cmd)
    np.testing.assert_allclose(np.abs(field).max(axis=0), peak, rtol=1e-4)
