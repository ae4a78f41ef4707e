"""The flow-model fit (paper Fig. 8G): known answers, robustness, and clear refusals."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from backend.characterise.flow_model import FitError, fit_flow_model, model_velocity
from hardware.sim.robot import FLOW_COUPLING

SPEEDS = np.repeat([0.0, 100.0, 200.0, 300.0, 400.0, 500.0], 2)
UP = np.tile([True, False], 6)


def test_the_papers_numbers_give_the_simulators_coupling() -> None:
    """62 µm/s upstream and 164 µm/s downstream in ū ≈ 400 µm/s at 40 Hz (Fig. 7I)."""
    fit = fit_flow_model([62.0, 164.0, 113.0, 113.0], [400.0, 400.0, 0.0, 0.0],
                         [True, False, True, False], [40.0] * 4)  # fmt: skip
    assert fit.frequencies_hz == (40.0,) and fit.v_roll_um_s == pytest.approx((113.0,))
    assert fit.coupling == pytest.approx(FLOW_COUPLING) and fit.profile == 1.0
    assert fit.stall_um_s == pytest.approx((113.0 / FLOW_COUPLING,))
    assert fit.v_roll_at(40.0) == pytest.approx(113.0)
    with pytest.raises(KeyError):
        fit.v_roll_at(20.0)


@given(
    v_roll=st.floats(20.0, 200.0),
    coupling=st.floats(0.02, 0.5),
    profile=st.floats(0.5, 1.5),
    seed=st.integers(0, 2**31 - 1),
)
def test_fit_recovers_v_roll_and_coupling_from_noisy_samples(
    v_roll: float, coupling: float, profile: float, seed: int
) -> None:
    rng = np.random.default_rng(seed)
    v = model_velocity(SPEEDS, UP, v_roll, coupling, profile)
    noisy = v + rng.normal(0.0, 0.5, v.shape)  # 0.5 µm/s of tracking noise
    phi = np.full(SPEEDS.shape, profile)
    fit = fit_flow_model(noisy.tolist(), SPEEDS.tolist(), UP.tolist(), [40.0] * 12, phi.tolist())
    assert fit.v_roll_um_s[0] == pytest.approx(v_roll, abs=1.0)
    assert fit.coupling == pytest.approx(coupling, abs=0.005)
    assert fit.coupling_mean == pytest.approx(fit.coupling * profile)


def test_one_wild_sample_does_not_drag_the_fit() -> None:
    v = model_velocity(SPEEDS, UP, 113.0, 0.13, 1.5)
    v[5] = 0.0  # a leg where the robot stuck to a cell
    fit = fit_flow_model(v.tolist(), SPEEDS.tolist(), UP.tolist(), [40.0] * 12, [1.5] * 12)
    assert fit.coupling == pytest.approx(0.13, rel=0.03)


def test_each_frequency_has_its_v_roll_and_all_share_one_coupling() -> None:
    freqs = np.repeat([20.0, 40.0, 60.0], len(SPEEDS))
    u, up = np.tile(SPEEDS, 3), np.tile(UP, 3)
    v_roll = {20.0: 56.5, 40.0: 113.0, 60.0: 169.5}  # κ 2πR f of the flow-40hz preset
    v = np.concatenate([model_velocity(SPEEDS, UP, v_roll[f], 0.1275, 1.5) for f in v_roll])
    fit = fit_flow_model(v.tolist(), u.tolist(), up.tolist(), freqs.tolist(), [1.5] * len(v))
    assert fit.frequencies_hz == (20.0, 40.0, 60.0)
    assert fit.v_roll_um_s == pytest.approx((56.5, 113.0, 169.5))
    assert fit.coupling == pytest.approx(0.1275)
    assert fit.stall_um_s == pytest.approx(tuple(x / (0.1275 * 1.5) for x in (56.5, 113.0, 169.5)))


@pytest.mark.parametrize(
    ("v", "u", "up", "f", "reason"),
    [
        ([1, 2], [0, 100], [True, True], [40, 40], "both upstream and downstream"),
        ([1, 2, 3, 4], [0, 100, 0, 100], [True, False, True, True], [40, 40, 20, 20],
         "at each frequency"),
        ([1, 2], [100, 100], [True, False], [40, 40], "2 or more distinct flows"),
        ([1, 2], [0, 0.0], [True, False], [40, 40], "2 or more distinct flows"),
        ([1, math.nan], [0, 100], [True, False], [40, 40], "finite"),
        ([1, 2], [0, 100], [True, False], [40, math.inf], "finite"),
        ([1, 2, 3], [0, 100], [True, False], [40, 40], "one length"),
    ],
)  # fmt: skip
def test_bad_samples_are_refused_with_a_reason(
    v: list[float], u: list[float], up: list[bool], f: list[float], reason: str
) -> None:
    with pytest.raises(FitError, match=reason):
        fit_flow_model(v, u, up, f)
