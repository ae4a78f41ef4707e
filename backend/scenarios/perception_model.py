"""A model of what the camera pipeline gets wrong, applied to the world's true state: the
navigator sees what ``--mode pipeline`` would show it without a frame being rendered (issue
#18 item 2, the escape policy's training env :mod:`backend.scenarios.nav_escape_env`).

Every figure is the product pipeline's, measured by ``parkour bench perception-error --fixes
all`` (docs/benchmarks.md, "Perception error"; :mod:`backend.scenarios.perception_error`):

* centre error |ĉ − c| p50 0.50 / p95 0.96 px: Gaussian per axis, σ = 0.42 px (a Rayleigh
  distance has p50 1.18·σ and p95 2.45·σ);
* robot position error p50 0.13 / p95 0.23 px: σ = 0.1 px per axis;
* steady velocity error p95 0.08 px/frame: σ_v = 0.033 px/frame per axis;
* after a change of a disk's true velocity (a bounce, > 1 px/frame) the estimate keeps the
  old one for s frames, s log-normal with median 2 and p95 10 frames (1 ≤ s ≤ 15);
* 0.51 missed disks per frame of ≈ 55 (each disk missed with p = 0.0093 in a frame) and 0.25
  false detections per frame (a static blob the size of a random disk, anywhere);
* ``latency`` [frames]: the navigator is shown the state that many frames old.

Rectangles and wall cells are shown as they are, late by the same latency.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, replace

import numpy as np

from hardware.sim.world import WorldSnapshot

__all__ = ["PerceptionModel", "PerceptionNoise"]


@dataclass(frozen=True, slots=True)
class PerceptionNoise:
    """The pipeline's error figures (module docstring); ``off()`` shows the truth."""

    centre_sigma_px: float = 0.42
    robot_sigma_px: float = 0.1
    velocity_sigma_px: float = 0.033  # [px/frame]
    change_px: float = 1.0  # [px/frame] a velocity change this large is a bounce
    settle_median: float = 2.0  # [frames]
    settle_p95: float = 10.0  # [frames]
    settle_max: int = 15  # [frames]
    miss_rate: float = 0.51 / 55.0  # per disk and frame
    false_rate: float = 0.25  # per frame

    @classmethod
    def off(cls) -> PerceptionNoise:
        return cls(0.0, 0.0, 0.0, math.inf, 0.0, 0.0, 0, 0.0, 0.0)


class PerceptionModel:
    """True snapshots in, the snapshots the navigator would be shown out (module docstring);
    seeded by ``rng``, one instance per run."""

    def __init__(
        self,
        rng: np.random.Generator,
        noise: PerceptionNoise | None = None,
        latency: int = 0,
    ) -> None:
        if latency < 0:
            raise ValueError(f"latency must be at least 0 frames, not {latency}")
        self.rng = rng
        self.noise = noise if noise is not None else PerceptionNoise()
        self.latency = latency
        self._queue: deque[WorldSnapshot] = deque(maxlen=latency + 1)
        self._true_vel: np.ndarray | None = None  # last frame's true disk velocities
        self._shown_vel: np.ndarray | None = None  # the estimate before noise
        self._hold = np.zeros(0, dtype=np.int64)  # frames the estimate stays old, per disk

    def __call__(self, snap: WorldSnapshot) -> WorldSnapshot:
        """What the navigator is shown after ``snap`` (the oldest of the last latency + 1)."""
        seen = self._perturbed(snap)
        if not self._queue:
            self._queue.extend([seen] * (self.latency + 1))
        self._queue.append(seen)
        return self._queue[0]

    def _settle(self, n: int) -> np.ndarray:
        nz = self.noise
        if nz.settle_median <= 0.0:
            return np.zeros(n, dtype=np.int64)
        spread = math.log(nz.settle_p95 / nz.settle_median) / 1.6449
        s = np.rint(nz.settle_median * np.exp(spread * self.rng.standard_normal(n)))
        return np.clip(s, 1, nz.settle_max).astype(np.int64)

    def _velocities(self, vel: np.ndarray) -> np.ndarray:
        """The tracker's estimate: the true velocity, but the old one for a few frames after a
        bounce."""
        if self._true_vel is None or self._true_vel.shape != vel.shape:
            self._true_vel, self._shown_vel = vel.copy(), vel.copy()
            self._hold = np.zeros(len(vel), dtype=np.int64)
            return vel.copy()
        assert self._shown_vel is not None
        changed = np.hypot(*(vel - self._true_vel).T) > self.noise.change_px
        fresh = changed & (self._hold == 0)
        self._hold[fresh] = self._settle(int(fresh.sum()))
        self._hold = np.maximum(self._hold - 1, 0)
        follow = (self._hold == 0) & ~fresh
        self._shown_vel[follow] = vel[follow]
        self._true_vel = vel.copy()
        return self._shown_vel.copy()

    def _perturbed(self, snap: WorldSnapshot) -> WorldSnapshot:
        nz, rng = self.noise, self.rng
        n = len(snap.obstacle_pos)
        vel = self._velocities(snap.obstacle_vel.reshape(-1, 2))
        pos = snap.obstacle_pos.reshape(-1, 2) + nz.centre_sigma_px * rng.standard_normal((n, 2))
        moving = ~snap.obstacle_static
        vel[moving] += nz.velocity_sigma_px * rng.standard_normal((int(moving.sum()), 2))
        radius, static = snap.obstacle_radius, snap.obstacle_static
        keep = rng.random(n) >= nz.miss_rate
        pos, vel, radius, static = pos[keep], vel[keep], radius[keep], static[keep]
        if n and rng.random() < nz.false_rate:
            w, h = snap.size
            pos = np.vstack([pos, rng.uniform((0.0, 0.0), (w, h))])
            vel = np.vstack([vel, np.zeros((1, 2))])
            radius = np.append(radius, snap.obstacle_radius[rng.integers(n)])
            static = np.append(static, True)
        robot = snap.robot_pos + nz.robot_sigma_px * rng.standard_normal(2)
        return replace(snap, robot_pos=robot, obstacle_pos=pos, obstacle_vel=vel,
                       obstacle_radius=radius, obstacle_static=static)  # fmt: skip
