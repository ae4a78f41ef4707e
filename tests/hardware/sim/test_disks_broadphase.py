"""The cached broad phase of ``step_disks`` reproduces the all-pairs reference bit for bit.

The reference below is the plain O(N²) algorithm (every pair tested every substep, resolved
in ``np.triu_indices`` order, vector wall reflection, ``rng.uniform`` per placement try);
the optimised module must give identical positions, velocities and contact counts.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hardware.sim.disks import Disks, n_substeps, random_disks, step_disks


def _ref_step(d: Disks, bounds: tuple[float, float] | None, dt: float, frac: float) -> int:
    d.vel[d.static] = 0.0
    top = float(np.max(np.linalg.norm(d.vel, axis=1))) * abs(dt)
    r_min = float(np.min(d.radius))
    steps = 1 if top == 0.0 or r_min <= 0.0 else max(1, math.ceil(top / (frac * r_min)))
    iu, ju = np.triu_indices(d.n, k=1)
    count = 0
    for _ in range(steps):
        d.pos += d.vel * (dt / steps)
        if bounds is not None:
            moving = ~d.static
            for axis, size in enumerate(bounds):
                lo, hi = d.radius, size - d.radius
                p, v = d.pos[:, axis], d.vel[:, axis]
                below, above = moving & (p < lo), moving & (p > hi)
                p[below] = 2 * lo[below] - p[below]
                p[above] = 2 * hi[above] - p[above]
                v[below] = np.abs(v[below])
                v[above] = -np.abs(v[above])
                np.clip(p, lo, np.maximum(lo, hi), out=p, where=moving)
        delta = d.pos[ju] - d.pos[iu]
        reach = d.radius[iu] + d.radius[ju]
        hit = (np.einsum("kd,kd->k", delta, delta) < reach**2) & ~(d.static[iu] & d.static[ju])
        for i, j in zip(iu[hit].tolist(), ju[hit].tolist(), strict=True):
            count += _ref_collide(d, i, j)
    return count


def _ref_collide(d: Disks, i: int, j: int) -> int:
    delta = d.pos[j] - d.pos[i]
    dist = float(math.hypot(delta[0], delta[1]))
    normal = delta / dist if dist > 1e-12 else np.array([1.0, 0.0])
    wi = 0.0 if d.static[i] else 1.0 / d.radius[i] ** 2
    wj = 0.0 if d.static[j] else 1.0 / d.radius[j] ** 2
    overlap = d.radius[i] + d.radius[j] - dist
    if overlap > 0.0:
        d.pos[i] -= normal * overlap * wi / (wi + wj)
        d.pos[j] += normal * overlap * wj / (wi + wj)
    approach = float(np.dot(d.vel[i] - d.vel[j], normal))
    if approach <= 0.0:
        return 0
    impulse = 2.0 * approach / (wi + wj)
    d.vel[i] -= impulse * wi * normal
    d.vel[j] += impulse * wj * normal
    return 1


def _assert_same(a: Disks, b: Disks) -> None:
    np.testing.assert_array_equal(a.pos, b.pos)
    np.testing.assert_array_equal(a.vel, b.vel)


@settings(max_examples=15, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    n_dynamic=st.integers(1, 40),
    n_static=st.integers(0, 6),
    dt=st.sampled_from([1.0, 0.5, 3.0, 8.0]),
    frac=st.sampled_from([0.25, 0.5]),
    walls=st.booleans(),
)
def test_step_matches_all_pairs_reference(
    seed: int, n_dynamic: int, n_static: int, dt: float, frac: float, walls: bool
) -> None:
    bounds = (900.0, 700.0)
    fast = random_disks(np.random.default_rng(seed), n_dynamic, n_static, (8, 30), (2, 12), bounds)
    ref = fast.copy()
    for _ in range(25):
        b = bounds if walls else None
        assert step_disks(fast, b, dt, frac) == _ref_step(ref, b, dt, frac)
    _assert_same(fast, ref)


def test_external_edits_between_calls_invalidate_the_cache() -> None:
    # Dense, fast disks so contacts, wall hits and clamps all happen.
    bounds = (600.0, 600.0)
    fast = random_disks(np.random.default_rng(5), 60, 4, (10, 30), (5, 15), bounds)
    ref = fast.copy()
    rng = np.random.default_rng(9)
    for frame in range(120):
        b = (600.0, 500.0) if frame >= 60 else bounds  # walls move inwards: clamps
        if frame % 17 == 3:  # teleport a disk onto another one
            for d in (fast, ref):
                d.pos[frame % 60] = d.pos[(frame + 1) % 60] + 1.0
        if frame == 40:  # resize a disk in place, freeze another
            for d in (fast, ref):
                d.radius[2] = 45.0
                d.static[7] = True
        if frame % 29 == 11:  # kick velocities
            kick = rng.normal(0.0, 10.0, size=fast.vel.shape)
            fast.vel += kick
            ref.vel += kick
        assert step_disks(fast, b) == _ref_step(ref, b, 1.0, 0.25)
        _assert_same(fast, ref)
    assert n_substeps(fast, 1.0) >= 1


@pytest.mark.parametrize("start_x", [-500.0, -100.0])
def test_disk_jumping_into_the_box_matches_reference(start_x: float) -> None:
    # Disk 0 starts far left of the box.  From x = −500 it is mirrored past the right wall and
    # clamped onto disk 2; from x = −100 it is mirrored (no clamp) onto disk 3: jumps far
    # beyond one substep's motion that the broad phase must notice.
    d = Disks(
        np.array([[start_x, 50], [100, 300], [395, 50], [125, 50], [115, 300]], dtype=float),
        np.array([[1, 0], [3, 2], [0, 0], [0, 0], [0, 0]], dtype=float),
        np.full(5, 10.0),
        np.array([False, False, True, start_x < -200, True]),  # 1 overlaps static 4
    )
    ref = d.copy()
    hits = 0
    for _ in range(30):
        n_hits = step_disks(d, (400.0, 400.0))
        assert n_hits == _ref_step(ref, (400.0, 400.0), 1.0, 0.25)
        hits += n_hits
    _assert_same(d, ref)
    assert hits >= 1
    np.testing.assert_array_equal(d.pos[[2, 4]], [[395, 50], [115, 300]])


def test_overlapping_static_disks_stay_put() -> None:
    d = Disks(
        np.array([[100.0, 100.0], [115.0, 100.0]]),
        np.zeros((2, 2)),
        np.full(2, 10.0),
        np.ones(2, dtype=bool),
    )
    assert step_disks(d, (400.0, 400.0)) == 0
    np.testing.assert_array_equal(d.pos, [[100.0, 100.0], [115.0, 100.0]])


def test_placement_draws_like_rng_uniform_per_try() -> None:
    bounds, radii_range, keep = (800.0, 600.0), (10.0, 40.0), [(400.0, 300.0, 60.0)]
    d = random_disks(np.random.default_rng(11), 30, 3, radii_range, (1, 2), bounds, keep_clear=keep)
    rng = np.random.default_rng(11)
    radii = rng.uniform(*radii_range, size=33)
    centres = [np.array([400.0, 300.0])]
    reach = [60.0]
    for r in radii:
        while True:
            c = rng.uniform([r, r], [bounds[0] - r, bounds[1] - r])
            if np.all(np.linalg.norm(np.array(centres) - c, axis=1) >= np.array(reach) + r):
                break
        centres.append(c)
        reach.append(float(r))
    np.testing.assert_array_equal(d.pos, np.array(centres[1:]))
    np.testing.assert_array_equal(d.radius, radii)
