"""The obstacle tracker's velocity at a bounce: with the manoeuvre restart the new velocity is
known a frame after the bounce, without it the 15-frame fit lags; noise never restarts it."""

from __future__ import annotations

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from backend.vision.config import TrackConfig
from backend.vision.motion import WindowVelocity
from backend.vision.obstacle_tracker import ObstacleTracker
from backend.vision.segment import Blobs

SHAPE = (600, 600)
BOUNCE = 20  # frame of the change of velocity
ON, OFF = TrackConfig(), TrackConfig(manoeuvre_px=None)


def _blobs(centre: tuple[float, float], r: float = 20.0) -> Blobs:
    x, y = centre
    box = np.array([[round(x - r), round(y - r), round(2 * r), round(2 * r)]], np.int64)
    return Blobs(box, np.array([centre], float), np.array([np.pi * r * r]),
                 np.array([False]), (np.zeros((0, 1, 2), np.int32),), 1)  # fmt: skip


def _track(
    v1: tuple[float, float], v2: tuple[float, float], noise: float, seed: int, cfg: TrackConfig
) -> list[np.ndarray]:
    """The velocity the tracker reports each frame for a disk that moves at ``v1`` until
    BOUNCE and at ``v2`` after, its centre measured with uniform noise of ±``noise`` px."""
    rng = np.random.default_rng(seed)
    tracker = ObstacleTracker(cfg)
    pos, out = np.array([300.0, 300.0]), []
    for frame in range(BOUNCE + 10):
        z = pos + rng.uniform(-noise, noise, 2)
        out.append(tracker.update(frame, _blobs((float(z[0]), float(z[1]))), SHAPE).velocities[0])
        pos = pos + np.asarray(v1 if frame < BOUNCE else v2)
    return out


speeds = st.tuples(st.floats(-8.0, 8.0), st.floats(-8.0, 8.0))


@settings(max_examples=60)
@given(v1=speeds, v2=speeds, seed=st.integers(0, 2**16))
def test_after_a_bounce_the_velocity_is_known_a_frame_later(
    v1: tuple[float, float], v2: tuple[float, float], seed: int
) -> None:
    assume(np.hypot(v2[0] - v1[0], v2[1] - v1[1]) >= 3.0)  # a glancing bounce is no manoeuvre
    v = _track(v1, v2, 0.3, seed, ON)
    # frame BOUNCE + 1 is the first sample after it: two points on the new line
    for frame in range(BOUNCE + 1, BOUNCE + 10):
        assert np.hypot(*(v[frame] - v2)) <= 0.85, frame  # 2 samples, ±0.3 px each axis
    assert np.hypot(*(v[BOUNCE] - v1)) <= 0.2


def test_without_the_restart_the_fit_lags_the_bounce() -> None:
    v1, v2 = (6.0, 0.0), (-6.0, 0.0)
    before = _track(v1, v2, 0.3, 1, OFF)
    after = _track(v1, v2, 0.3, 1, ON)
    assert np.hypot(*(before[BOUNCE + 3] - v2)) > 6.0  # still moving the old way
    assert np.hypot(*(after[BOUNCE + 3] - v2)) < 0.5


@settings(max_examples=60)
@given(v=speeds, seed=st.integers(0, 2**16))
def test_measurement_noise_never_restarts_the_fit(v: tuple[float, float], seed: int) -> None:
    # without a bounce the restart changes nothing: the same velocities to the last bit
    on = _track(v, v, 0.5, seed, ON)
    off = _track(v, v, 0.5, seed, OFF)
    assert all(np.array_equal(a, b) for a, b in zip(on, off, strict=True))


def test_restart_keeps_only_the_last_sample() -> None:
    w = WindowVelocity(15)
    w.restart()  # empty: nothing to keep
    assert len(w) == 0
    for t in range(5):
        w.add(t, (2.0 * t, 0.0))
    w.restart()
    assert len(w) == 1 and w.velocity() == (0.0, 0.0)
    w.add(6, (2.0, 3.0))
    assert w.velocity() == (-3.0, 1.5)  # from (8, 0) at frame 4
