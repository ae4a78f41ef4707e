import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from backend.vision import VisionError, um_per_px
from backend.vision.motion import AlphaBeta, WindowVelocity

speed = st.floats(-5, 5, allow_nan=False)


@settings(max_examples=50, deadline=None)
@given(speed, speed, st.lists(st.integers(0, 40), min_size=2, max_size=15, unique=True))
def test_window_velocity_is_exact_on_straight_motion_with_gaps(
    vx: float, vy: float, frames: list[int]
) -> None:
    w = WindowVelocity(15)
    for t in sorted(frames):
        w.add(t, (3.0 + vx * t, -2.0 + vy * t))
    v = w.velocity()
    assert v == pytest.approx((vx, vy), abs=1e-9)


def test_window_keeps_only_the_last_samples() -> None:
    w = WindowVelocity(3)
    for t in range(10):
        w.add(t, (float(t * t), 0.0))  # accelerating: the fit sees only the last 3
    assert w.velocity()[0] == pytest.approx(16.0)
    assert len(w) == 3


def test_alpha_beta_converges_to_constant_velocity() -> None:
    rng = np.random.default_rng(0)
    f = AlphaBeta((0.0, 0.0), alpha=0.85, beta=0.3)
    for t in range(1, 80):
        f.update(np.array([2.0 * t, -1.0 * t]) + rng.normal(0, 0.2, 2))
    np.testing.assert_allclose(f.v, [2.0, -1.0], atol=0.15)
    np.testing.assert_allclose(f.predict(), [160.0, -80.0], atol=1.0)


def test_um_per_px() -> None:
    assert um_per_px(3.45, 4.0) == pytest.approx(0.8625)
    assert um_per_px(3.45, 4.0, binning=2) == pytest.approx(1.725)
    with pytest.raises(VisionError):
        um_per_px(0.0, 4.0)


def test_window_velocity_stays_exact_over_a_long_track() -> None:
    w = WindowVelocity(15)
    w._REBASE = 100  # exercise re-basing of the running sums
    for t in range(0, 5000, 3):
        w.add(t, (1000.0 + 1.5 * t, 20.0 - 0.25 * t))
    assert w.velocity() == pytest.approx((1.5, -0.25), abs=1e-9)
    w.clear()
    assert w.velocity() == (0.0, 0.0)
