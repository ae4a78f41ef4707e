"""The speed-model fit (paper Fig. 8D): known answers, robustness, and clear refusals."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from backend.characterise.speed_model import FitError, fit_speed_model, model_speed
from hardware.sim.robot import PRESETS, rolling_speed

FREQS = [5.0, 10, 20, 30, 40, 50, 55, 60, 65, 70, 80, 90, 100]


def test_the_model_is_the_simulators_rolling_model() -> None:
    p = PRESETS["characterisation"]
    ours = model_speed(np.array(FREQS), p.kappa, p.step_out_hz, p.radius_um)
    assert ours == pytest.approx([rolling_speed(p, f) for f in FREQS], rel=1e-12)


@given(
    kappa=st.floats(0.02, 0.2),
    step_out=st.floats(20.0, 90.0),
    seed=st.integers(0, 2**31 - 1),
)
def test_fit_recovers_kappa_and_step_out_from_noisy_samples(
    kappa: float, step_out: float, seed: int
) -> None:
    rng = np.random.default_rng(seed)
    f = np.linspace(4.0, 1.6 * step_out, 16)
    v = model_speed(f, kappa, step_out, 5.0)
    noisy = v + rng.normal(0.0, 0.01 * v.max(), v.shape)  # 1 % of the top speed
    fit = fit_speed_model(f.tolist(), noisy.tolist(), 5.0)
    assert fit.kappa == pytest.approx(kappa, rel=0.03)
    assert fit.step_out_hz == pytest.approx(step_out, rel=0.05)
    assert fit.top_speed_um_s == pytest.approx(fit.kappa * 2 * math.pi * 5.0 * fit.step_out_hz)


def test_one_wild_sample_does_not_drag_the_fit() -> None:
    f = np.array(FREQS)
    v = model_speed(f, 0.069, 60.0, 5.0)
    v[3] = 0.0  # a trial where the robot stuck to the floor
    fit = fit_speed_model(f.tolist(), v.tolist(), 5.0)
    assert fit.kappa == pytest.approx(0.069, rel=0.02)
    assert fit.step_out_hz == pytest.approx(60.0, rel=0.02)


@pytest.mark.parametrize(
    ("freqs", "speeds", "radius", "reason"),
    [
        ([10, 20], [1, 2], 5.0, "3 or more"),
        ([10, 10, 10], [1, 2, 3], 5.0, "3 or more"),
        ([10, 20, math.nan], [1, 2, 3], 5.0, "finite"),
        ([10, 20, 30], [1, 2, math.inf], 5.0, "finite"),
        ([10, 20, 30], [1, 2], 5.0, "same length"),
        ([10, 20, 30], [1, 2, 3], 0.0, "radius"),
    ],
)
def test_bad_samples_are_refused_with_a_reason(
    freqs: list[float], speeds: list[float], radius: float, reason: str
) -> None:
    with pytest.raises(FitError, match=reason):
        fit_speed_model(freqs, speeds, radius)


def test_the_fit_s_standard_errors_cover_the_truth_of_noisy_samples() -> None:
    p = PRESETS["characterisation"]
    rng = np.random.default_rng(7)
    f = np.array(FREQS)
    v = model_speed(f, p.kappa, p.step_out_hz, p.radius_um) + rng.normal(0.0, 2.0, f.size)
    fit = fit_speed_model(list(f), list(v), p.radius_um)
    assert fit.kappa_se is not None and fit.step_out_se_hz is not None
    assert 0 < fit.kappa_se < 0.05 * p.kappa and 0 < fit.step_out_se_hz < 5.0
    assert abs(fit.kappa - p.kappa) < 4 * fit.kappa_se
    assert abs(fit.step_out_hz - p.step_out_hz) < 4 * fit.step_out_se_hz
