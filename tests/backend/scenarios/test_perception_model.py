"""The camera pipeline's error model: latency shows old frames, the noise has the measured
spread, a bounce is seen a few frames late, and off shows the truth."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from backend.scenarios.perception_model import PerceptionModel, PerceptionNoise
from hardware.sim.scenes import dense_field
from hardware.sim.world import WorldSnapshot


def snapshots(n: int) -> list[WorldSnapshot]:
    world = dense_field(3).world
    return [world.step() for _ in range(n)]


@pytest.mark.parametrize("latency", [0, 1, 3])
def test_latency_shows_the_frame_that_many_frames_old(latency: int) -> None:
    snaps = snapshots(8)
    model = PerceptionModel(np.random.default_rng(0), PerceptionNoise.off(), latency)
    shown = [model(s) for s in snaps]
    for t, seen in enumerate(shown):
        old = snaps[max(t - latency, 0)]
        assert seen.frame == old.frame
        np.testing.assert_array_equal(seen.robot_pos, old.robot_pos)
        np.testing.assert_array_equal(seen.obstacle_pos, old.obstacle_pos)
    with pytest.raises(ValueError, match="latency"):
        PerceptionModel(np.random.default_rng(0), latency=-1)


def test_the_noise_has_the_pipelines_measured_spread() -> None:
    snap = snapshots(1)[0]
    model = PerceptionModel(np.random.default_rng(1), PerceptionNoise(miss_rate=0.0))
    errors, misses, falses = [], 0, 0
    for _ in range(300):
        seen = model(snap)
        k = min(len(seen.obstacle_pos), len(snap.obstacle_pos))
        errors.append(np.hypot(*(seen.obstacle_pos[:k] - snap.obstacle_pos[:k]).T))
        falses += len(seen.obstacle_pos) - len(snap.obstacle_pos)
    err = np.concatenate(errors)
    p50, p95 = np.percentile(err, [50, 95])
    assert 0.42 < p50 < 0.58 and 0.85 < p95 < 1.1, (p50, p95)  # measured: 0.50 / 0.96 px
    assert 40 < falses < 110  # 0.25 per frame
    missing = PerceptionModel(np.random.default_rng(2), PerceptionNoise(false_rate=0.0))
    misses = sum(len(snap.obstacle_pos) - len(missing(snap).obstacle_pos) for _ in range(300))
    assert 90 < misses < 220, misses  # 0.51 of 55 disks per frame


def test_a_bounce_is_seen_a_few_frames_late() -> None:
    """Every disk reverses at frame 5: its estimate keeps the old velocity 1–15 frames, a
    median of about 2 (measured: p50 2, p95 10 frames to settle)."""
    base = snapshots(1)[0]
    n = len(base.obstacle_vel)
    lag = replace(PerceptionNoise.off(), change_px=1.0, settle_median=2.0, settle_p95=10.0)
    model = PerceptionModel(np.random.default_rng(3), replace(lag, settle_max=15))
    late = np.zeros(n, dtype=int)
    for t in range(30):
        vel = base.obstacle_vel * (1.0 if t < 5 else -1.0)
        seen = model(replace(base, obstacle_vel=vel))
        stale = np.all(np.isclose(seen.obstacle_vel, base.obstacle_vel), axis=1) & (t >= 5)
        late += stale
    moving = np.hypot(*base.obstacle_vel.T) > 0.5
    assert late[moving].min() >= 1 and late[moving].max() <= 15
    assert 1.0 <= np.median(late[moving]) <= 3.0, late[moving]
