"""The hard-camera suite's model (issue #14 item 3): the text form parses into the named fields,
bad text or values are refused with the reason, and every draw is fixed by the seed."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hardware.sim.perturb import Perturbations


def test_the_text_form_sets_the_named_fields_and_leaves_the_rest_clean() -> None:
    p = Perturbations.parse("defocus=2.5, noise=8,latency=2,drop=0.05,out-of-focus=0.3")
    assert p == Perturbations(defocus=2.5, noise=8.0, latency=2, drop=0.05, out_of_focus=0.3)
    assert Perturbations.parse("") == Perturbations() and not Perturbations().active
    assert p.active and p.describe() == "defocus=2.5,noise=8,drop=0.05,latency=2,out-of-focus=0.3"
    assert Perturbations.parse(p.describe()) == p
    assert Perturbations.parse("out_of_focus=1,touching=4.0").touching == 4


@pytest.mark.parametrize(
    ("text", "reason"),
    [
        ("blur=2", "unknown perturbation 'blur=2'"),
        ("defocus", "unknown perturbation 'defocus'"),
        ("seed=3", "unknown perturbation"),
        ("noise=loud", "noise needs a number"),
        ("latency=4", "latency must be in [0, 3]"),
        ("latency=1.5", "latency must be a whole number"),
        ("drop=1", "drop must be in [0, 0.9]"),
        ("vignette=-0.1", "vignette must be in [0, 0.9]"),
        ("defocus=nan", "defocus must be in"),
        ("rbc=0.5,rbc=1", "rbc given twice"),
    ],
)
def test_bad_text_is_refused_with_the_reason(text: str, reason: str) -> None:
    with pytest.raises(ValueError, match=reason.replace("[", r"\[").replace("]", r"\]")):
        Perturbations.parse(text)


def test_a_drop_rate_p_drops_about_p_of_the_frames_and_the_seed_fixes_which() -> None:
    """Binomial: 20 000 frames at p = 0.1 lie within 4 standard deviations (±0.0085)."""
    n, p = 20_000, 0.1
    a = np.array([Perturbations(drop=p, seed=7).dropped(k) for k in range(n)])
    assert abs(a.mean() - p) < 4 * math.sqrt(p * (1 - p) / n)
    again = np.array([Perturbations(drop=p, seed=7).dropped(k) for k in range(n)])
    other = np.array([Perturbations(drop=p, seed=8).dropped(k) for k in range(n)])
    assert np.array_equal(a, again) and not np.array_equal(a, other)
    assert not any(Perturbations(seed=7).dropped(k) for k in range(100))


@given(st.floats(0.0, 0.9), st.integers(1, 500), st.integers(0, 10_000), st.integers(0, 99))
def test_the_lamp_drifts_as_a_sinusoid_of_the_stated_amplitude_and_period(
    amplitude: float, period: int, frame: int, seed: int
) -> None:
    p = Perturbations(drift=amplitude, drift_period=float(period), seed=seed)
    g = p.illumination(frame)
    assert 1.0 - amplitude - 1e-12 <= g <= 1.0 + amplitude + 1e-12
    assert p.illumination(frame) == g  # a pure function of the frame
    assert p.illumination(frame + period) == pytest.approx(g, abs=1e-9)  # one period later


def test_the_drift_reaches_its_amplitude_over_a_period() -> None:
    p = Perturbations(drift=0.3, drift_period=100.0, seed=1)
    g = np.array([p.illumination(k) for k in range(100)])
    assert g.max() == pytest.approx(1.3, abs=0.002) and g.min() == pytest.approx(0.7, abs=0.002)
    assert Perturbations().illumination(12) == 1.0


def test_a_fraction_of_cells_is_chosen_per_cell_by_the_seed() -> None:
    p = Perturbations(seed=3)
    picked = [p.chosen(0.3, cell, 4) for cell in range(4000)]
    assert np.mean(picked) == pytest.approx(0.3, abs=0.03)
    assert picked == [p.chosen(0.3, cell, 4) for cell in range(4000)]
    assert picked != [p.chosen(0.3, cell, 5) for cell in range(4000)]  # another look, others
    assert not any(p.chosen(0.0, cell, 4) for cell in range(100))
