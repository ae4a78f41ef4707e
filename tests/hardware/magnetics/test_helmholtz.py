"""Helmholtz calibration (Table S3) against numerical Biot–Savart integration; clamping."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hardware.magnetics.field import peak_axis_field, rotating_field, rotation_axis
from hardware.magnetics.helmholtz import (
    MU0,
    PAPER_PAIRS,
    CoilLimits,
    HelmholtzRig,
    biot_savart_field,
    clamp_command,
)
from hardware.protocols import FieldCommand


def test_paper_pairs_match_table_s4() -> None:
    small, medium, large = (PAPER_PAIRS[k] for k in ("small", "medium", "large"))
    assert (small.turns, medium.turns, large.turns) == (368, 368, 260)
    assert (small.separation, small.radius) == (0.026, 0.026)
    assert (medium.separation, medium.radius) == (0.066, 0.035)
    assert (large.separation, large.radius) == (0.084, 0.054)
    assert small.mounting == "horizontal" and medium.mounting == large.mounting == "vertical"


@pytest.mark.parametrize("name", ["small", "medium", "large"])
def test_centre_field_matches_numerical_biot_savart(name: str) -> None:
    pair = PAPER_PAIRS[name]
    numeric = biot_savart_field(pair, [0.0, 0.0, 0.0], current=1.0)
    assert abs(numeric[0]) < 1e-9 and abs(numeric[1]) < 1e-9
    assert numeric[2] == pytest.approx(pair.center_mT_per_A, rel=1e-5)


@pytest.mark.parametrize("name", ["small", "medium", "large"])
def test_on_axis_profile_matches_numerical_biot_savart(name: str) -> None:
    pair = PAPER_PAIRS[name]
    for z in (-0.4 * pair.separation, 0.005, 0.3 * pair.separation):
        numeric = biot_savart_field(pair, [0.0, 0.0, z])
        assert numeric[2] == pytest.approx(float(pair.on_axis_field_per_amp(z)), rel=1e-5)


def test_small_pair_is_a_true_helmholtz_pair_with_a_flat_centre() -> None:
    small = PAPER_PAIRS["small"]  # H = R: the second derivative vanishes at the centre
    b = small.on_axis_field_per_amp(np.array([0.0, 0.002]))
    assert abs(b[1] / b[0] - 1) < 1e-3
    assert 12.0 < small.center_mT_per_A < 13.5


def test_currents_and_field_are_inverse_with_axis_mapping() -> None:
    rig = HelmholtzRig(axes=("+y", "-x", "+z"))
    field = np.array([1.0, -2.0, 0.5])
    amps = rig.currents_for(field)
    np.testing.assert_allclose(amps, [-2.0, -1.0, 0.5] / rig.mT_per_A)
    np.testing.assert_allclose(rig.field_for(amps), field)


def test_bad_axis_mapping_is_rejected() -> None:
    with pytest.raises(ValueError):
        HelmholtzRig(axes=("+x", "+x", "+z"))
    with pytest.raises(ValueError):
        HelmholtzRig(axes=("+x", "+w", "+z"))


@settings(max_examples=40, deadline=None)
@given(
    alpha=st.floats(-math.pi, math.pi),
    beta=st.floats(0.0, math.pi),
    axes=st.permutations(["x", "y", "z"]),
    signs=st.lists(st.sampled_from("+-"), min_size=3, max_size=3),
)
def test_channel_frame_rotates_about_the_mapped_axis(
    alpha: float, beta: float, axes: list[str], signs: list[str]
) -> None:
    x, y, z = (s + a for s, a in zip(signs, axes, strict=True))
    rig = HelmholtzRig(axes=(x, y, z))
    cmd = FieldCommand(alpha, beta, 10.0, 1.0)
    ch = rig.to_channels(cmd)
    t = np.linspace(0, 0.1, 33)
    channel_field = rotating_field(t, ch.alpha, ch.beta, 20 * math.pi, 1.0)
    image = rig.field_for(channel_field / rig.mT_per_A)
    # Mapped back to the image frame, the channel-frame field rotates about n̂ in the same sense.
    n = rotation_axis(alpha, beta)
    np.testing.assert_allclose(image @ n, 0.0, atol=1e-9)
    assert np.dot(np.cross(image[0], image[1]), n) > 0


@settings(max_examples=60, deadline=None)
@given(
    alpha=st.floats(-math.pi, math.pi),
    beta=st.floats(0.0, math.pi),
    f=st.floats(-50.0, 500.0),
    b0=st.floats(-5.0, 50.0),
    u=st.tuples(*[st.floats(-10.0, 10.0)] * 3) | st.none(),
)
def test_clamped_commands_respect_every_limit(
    alpha: float, beta: float, f: float, b0: float, u: tuple[float, float, float] | None
) -> None:
    rig = HelmholtzRig(limits=CoilLimits(max_current=(0.5, 0.8, 0.3), max_field=6.0))
    out = clamp_command(FieldCommand(alpha, beta, f, b0, u), rig).command
    assert 0.0 <= out.frequency <= rig.limits.max_frequency
    assert out.amplitude >= 0.0
    assert out.amplitude + math.hypot(*(out.uniform or (0, 0, 0))) <= 6.0 + 1e-9
    amps = np.abs(rig.matrix) @ peak_axis_field(out) / rig.mT_per_A
    assert np.all(amps <= np.array(rig.limits.max_current) + 1e-9)


def test_clamp_reports_reasons_and_keeps_safe_commands() -> None:
    rig = HelmholtzRig()
    safe = FieldCommand.roll_toward(0.3, 20.0, 1.0)
    assert clamp_command(safe, rig) == clamp_command(safe, rig)
    assert not clamp_command(safe, rig).clamped
    assert clamp_command(safe, rig).command == safe
    hot = clamp_command(FieldCommand(0.0, 0.0, 200.0, 9.0), rig)
    assert hot.clamped and len(hot.reasons) == 2
    nan = clamp_command(FieldCommand(float("nan"), 1.0, 1.0, 1.0), rig)
    assert nan.command.is_off and nan.clamped


def test_axis_currents_known_answers() -> None:
    """The dashboard's coil-current graph: peak current per pair, I = B / (μ0 N R² /
    (R² + H²/4)^1.5) for the pair on that axis, zero on the others."""
    rig = HelmholtzRig()  # medium on +x, large on +y, small on +z (Table S3)

    def k(pair: str) -> float:
        p = PAPER_PAIRS[pair]
        return 1e3 * MU0 * p.turns * p.radius**2 / (p.radius**2 + p.separation**2 / 4) ** 1.5

    x, y, z = rig.axis_currents(FieldCommand(uniform=(2.0, 0.0, 0.0)))
    assert x == pytest.approx(2.0 / k("medium"), rel=1e-9)
    assert (y, z) == (0.0, 0.0)
    # a planar roll toward +x rotates in the x–z plane: B0 peaks on x and z, none on y
    x, y, z = rig.axis_currents(FieldCommand.roll_toward(0.0, 10.0, 3.0))
    assert x == pytest.approx(3.0 / k("medium"), rel=1e-9)
    assert y == pytest.approx(0.0, abs=1e-12)
    assert z == pytest.approx(3.0 / k("small"), rel=1e-9)
    assert rig.axis_currents(FieldCommand.off()) == (0.0, 0.0, 0.0)
    # a camera turned by 90°: channel 1 (large) drives image x, so a pure-x field loads it
    turned = HelmholtzRig(axes=("+y", "-x", "+z"))
    x, y, z = turned.axis_currents(FieldCommand(uniform=(-2.0, 0.0, 0.0)))
    assert x == pytest.approx(2.0 / k("large"), rel=1e-9)
    assert (y, z) == (0.0, 0.0)


def test_axis_currents_follow_the_host_clamp() -> None:
    """A field over the current limit is scaled down before it is sent: so is its current."""
    rig = HelmholtzRig(limits=CoilLimits(max_current=(0.1, 1.0, 1.0), max_field=10.0))
    x, _, _ = rig.axis_currents(FieldCommand(uniform=(9.0, 0.0, 0.0)))
    assert x == pytest.approx(0.1, rel=1e-6)
