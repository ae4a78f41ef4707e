"""Dropped frames and latency between the simulated sensor and the loop: a latency of k delivers
frame n − k in period n, exactly; a dropped frame's number never arrives."""

from __future__ import annotations

import pytest

from hardware.sim.camera import SimCamera
from hardware.sim.perturb import Perturbations
from hardware.sim.render import RenderConfig, Renderer
from hardware.sim.scenes import open_field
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


def test_the_sim_camera_delivers_through_the_link() -> None:
    """Lockstep: each read steps the world until a frame arrives, so a latency of 2 makes the
    first read step three times and return frame 0; dropped frames' seqs are skipped."""
    camera_seed = Perturbations(drop=0.25, latency=2, seed=3)
    world = open_field(0, size=(200, 160), n_dynamic=2, n_static=0, radius_range=(10, 15),
                       robot_radius=10.0, robot_speed=4.0).world  # fmt: skip
    renderer = Renderer.for_world(world, RenderConfig(perturb=camera_seed))
    camera = SimCamera(world, renderer, mode="lockstep")
    first = camera.read(1.0)
    kept = [n for n in range(40) if not camera_seed.dropped(n)]
    assert first.seq == kept[0] and world.frame == kept[0] + 3
    seqs = [first.seq] + [camera.read(1.0).seq for _ in range(len(kept) - 1)]
    assert seqs == kept
    assert world.frame == kept[-1] + 3  # always two frames behind the world
