"""The paper's DQN escape controller: greedy arg max Q_θ, without the product's one-step
collision filter (:class:`models.rl_controller.RLEscapeController` skips actions whose
one-frame forecast collides; the paper's policy does not).  Used by ``parkour sim --paper``."""

from __future__ import annotations

import numpy as np

from models.escape_env import build_observation
from models.rl_controller import RLEscapeController
from planners.escape.types import FloatArray


class GreedyRLEscape(RLEscapeController):
    """:class:`RLEscapeController` whose :meth:`choose` is the unfiltered arg max Q."""

    def choose(
        self,
        robot_pos: FloatArray,
        robot_speed: float,
        centres: FloatArray,
        safety_radii: FloatArray,
        velocities: FloatArray,
    ) -> int:
        cfg = self.config
        obs = build_observation(
            robot_pos, centres, safety_radii, velocities, cfg.d_max, cfg.v_c_max, cfg.n_nearest
        )
        return int(np.argmax(self.policy.q_values(obs)))
