"""Standard errors of least-squares parameters: the textbook answer for a straight line, and
none when the samples cannot tell."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from backend.characterise.uncertainty import standard_errors


@given(n=st.integers(4, 40), seed=st.integers(0, 2**31 - 1))
def test_a_straight_line_s_errors_are_the_textbook_ones(n: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    x = np.sort(rng.uniform(0.0, 10.0, n))
    if np.ptp(x) < 1e-3:
        return
    y = 3.0 + 2.0 * x + rng.normal(0.0, 0.5, n)
    design = np.column_stack([np.ones(n), x])
    coef = np.linalg.lstsq(design, y, rcond=None)[0]
    r = design @ coef - y
    se_intercept, se_slope = standard_errors(design, r)
    s2 = float(np.sum(r**2)) / (n - 2)
    sxx = float(np.sum((x - x.mean()) ** 2))
    assert se_slope == pytest.approx(math.sqrt(s2 / sxx), rel=1e-6)
    assert se_intercept == pytest.approx(math.sqrt(s2 * (1 / n + x.mean() ** 2 / sxx)), rel=1e-6)


def test_too_few_samples_or_a_singular_design_tell_nothing() -> None:
    assert standard_errors(np.ones((2, 2)), np.zeros(2)) == [None, None]
    same = np.column_stack([np.ones(5), np.ones(5)])
    assert standard_errors(same, np.ones(5)) == [None, None]


def test_a_parameter_the_samples_do_not_move_has_no_error_and_spoils_none_other() -> None:
    x = np.arange(6.0)
    design = np.column_stack([np.ones(6), x, np.zeros(6)])  # the third moves nothing
    r = np.array([0.1, -0.2, 0.1, 0.05, -0.1, 0.05])
    with_it = standard_errors(design, r)
    alone = standard_errors(design[:, :2], r)
    assert with_it[2] is None and with_it[:2] == pytest.approx(alone)
