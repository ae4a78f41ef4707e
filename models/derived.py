"""Derived per-obstacle features computed from the paper's 16-dim observation (numpy).

For each of the 4 obstacle rows of the (already input-scaled) observation
``[Δx, Δy, v_x, v_y]`` it appends the distance ``‖Δ‖``, the radial velocity ``v·Δ/‖Δ‖``
(> 0: the obstacle moves away from the robot) and the tangential velocity ``v × Δ/‖Δ‖``;
zero (padding) rows give zeros.  The observation itself stays the paper's 16 numbers; this
is a fixed, untrained layer in front of the Q-network (the ``strong-derived`` study preset),
mirrored in torch by :class:`models.features.DerivedFlatten`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

N_ROWS = 4
EPS = 1e-6
DERIVED_DIM = 16 + 3 * N_ROWS


def derive(x: NDArray[Any]) -> NDArray[np.float32]:
    """(..., 16) scaled observations → (..., 28): the 16 inputs, 4 distances, 4 radial and
    4 tangential velocities."""
    x = np.asarray(x, dtype=np.float32)
    rows = x.reshape(*x.shape[:-1], N_ROWS, 4)
    dx, dy, vx, vy = rows[..., 0], rows[..., 1], rows[..., 2], rows[..., 3]
    dist = np.sqrt(dx * dx + dy * dy)
    inv = np.float32(1.0) / (dist + np.float32(EPS))
    radial = (vx * dx + vy * dy) * inv
    tangential = (vy * dx - vx * dy) * inv
    return np.concatenate([x, dist, radial, tangential], axis=-1).astype(np.float32)
