"""Dropped frames and latency between the simulated sensor and the loop: a latency of k delivers
frame n − k in period n, exactly; a dropped frame's number never arrives."""

from __future__ import annotations

import pytest

from hardware.sim.perturb import Perturbations
from hardware.sim.transport import FrameLink


@pytest.mark.parametrize("k", [0, 1, 2, 3])
def test_a_latency_of_k_delays_every_frame_by_exactly_k(k: int) -> None:
    link: FrameLink[str] = FrameLink(Perturbations(latency=k))
    got = [link.push(n, f"frame {n}") for n in range(12)]
    assert got == [None] * k + [f"frame {n}" for n in range(12 - k)]


def test_dropped_frames_never_arrive_and_the_rest_keep_their_delay() -> None:
    p = Perturbations(drop=0.3, latency=2, seed=11)
    link: FrameLink[int] = FrameLink(p)
    got = [link.push(n, n) for n in range(400)]
    lost = {n for n in range(398) if p.dropped(n)}
    assert 0.2 < len(lost) / 398 < 0.4
    for n, item in enumerate(got):
        expected = None if n < 2 or (n - 2) in lost else n - 2
        assert item == expected
