"""A fixed (untrained) per-feature input scale in front of SB3's Q-network (``strong`` preset).

The paper normalises positions by D_max = √(W² + H²) ≈ 2828 px, so a neighbour 80 px away
enters the network as ≈ 0.03 while velocities are O(1); multiplying the position features by
``D_max / 100 px`` puts both on the same scale (pure optimisation conditioning: the env and
its observation stay exactly the paper's, and the runtime MLP applies the same vector).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import torch as th
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

from models.derived import DERIVED_DIM, EPS, N_ROWS


class ScaledFlatten(BaseFeaturesExtractor):
    """features = flatten(obs) · scale (a constant buffer, saved with the model)."""

    def __init__(self, observation_space: gym.Space[Any], scale: Sequence[float]) -> None:
        n = int(observation_space.shape[0])  # type: ignore[index]
        super().__init__(observation_space, n)
        if len(scale) != n:
            raise ValueError(f"scale needs {n} entries, got {len(scale)}")
        self.scale: th.Tensor
        self.register_buffer("scale", th.tensor(list(scale), dtype=th.float32))

    def forward(self, observations: th.Tensor) -> th.Tensor:
        return th.flatten(observations, start_dim=1) * self.scale


def position_scale(d_max: float, length: float = 100.0, k: int = 4) -> list[float]:
    """Input scale: positions ×(D_max / length), velocities ×1, for k obstacle rows."""
    return [d_max / length, d_max / length, 1.0, 1.0] * k


class DerivedFlatten(ScaledFlatten):
    """ScaledFlatten plus distance, radial and tangential velocity per row (28 features).

    The torch twin of :func:`models.derived.derive` (same formula, float32).
    """

    def __init__(self, observation_space: gym.Space[Any], scale: Sequence[float]) -> None:
        super().__init__(observation_space, scale)
        self._features_dim = DERIVED_DIM

    def forward(self, observations: th.Tensor) -> th.Tensor:
        x = super().forward(observations)
        rows = x.reshape(x.shape[0], N_ROWS, 4)
        dx, dy, vx, vy = rows[..., 0], rows[..., 1], rows[..., 2], rows[..., 3]
        dist = th.sqrt(dx * dx + dy * dy)
        inv = 1.0 / (dist + EPS)
        radial = (vx * dx + vy * dy) * inv
        tangential = (vy * dx - vx * dy) * inv
        return th.cat([x, dist, radial, tangential], dim=1)
