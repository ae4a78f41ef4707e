"""The DQN escape controller for the navigator (satisfies planners.escape.types.EscapeController).

Each frame it builds the paper's 16-dim observation, ranks the 9 actions by Q_θ and takes the
best one whose one-frame prediction (robot moves v_m·d_a, obstacles move by their velocity)
keeps every obstacle outside r_i + R = r_i^sim − δ.  When no action is safe it holds
(action 0) rather than driving into an obstacle, as the paper observes of its policy.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from models.escape_env import DIRECTIONS, EscapeEnvConfig, build_observation
from models.policy import QMLP, SHIPPED, load_policy
from planners.escape.types import EscapeCase, EscapeDecision, FloatArray


@dataclass(frozen=True, slots=True)
class QChoice:
    """One frame's ranking: the chosen action (0 = stay, 1..8 = 0°, 45°, …, 315° in image
    axes), Q_θ of all nine actions, and the actions the one-frame filter vetoed."""

    action: int
    q: NDArray[np.floating[Any]]
    vetoed: tuple[int, ...]


def one_step_clearance(
    robot_pos: FloatArray,
    robot_speed: float,
    centres: FloatArray,
    safety_radii: FloatArray,
    velocities: FloatArray,
    delta: float,
) -> FloatArray:
    """Per action a, min_i ‖m + v_m·d_a − (c_i + v_i)‖ − (r_i^sim − δ) [px] one frame ahead.

    r_i^sim − δ = r_i + R, so a negative entry predicts a collision after action a (robot
    moves first, each obstacle by its current velocity); +inf for every action without
    obstacles.  Shape (9,).
    """
    if len(centres) == 0:
        return np.full(len(DIRECTIONS), np.inf)
    moves = robot_pos + robot_speed * DIRECTIONS  # (9, 2) next robot positions
    diff = moves[:, None, :] - (centres + velocities)[None, :, :]
    dist = np.sqrt(np.einsum("aij,aij->ai", diff, diff))
    return np.min(dist - (safety_radii - delta)[None, :], axis=1)


class RLEscapeController:
    """Greedy DQN policy with a one-step collision filter; stateless between frames.

    ``config`` supplies the training normalisation (D_max, v_c,max) and δ.  With
    ``collision_filter=False`` it is the paper's policy exactly: the unfiltered arg max Q_θ
    (``parkour sim --paper``).
    """

    def __init__(
        self,
        policy: QMLP | Path | str = SHIPPED,
        config: EscapeEnvConfig | None = None,
        collision_filter: bool = True,
    ):
        self.policy = policy if isinstance(policy, QMLP) else load_policy(policy)
        self.config = config or EscapeEnvConfig()
        self.collision_filter = collision_filter
        self.last_action = 0

    def reset(self) -> None:
        self.last_action = 0

    def choose(
        self,
        robot_pos: FloatArray,
        robot_speed: float,
        centres: FloatArray,
        safety_radii: FloatArray,
        velocities: FloatArray,
    ) -> int:
        """Best-Q action that avoids a predicted collision next frame (0 if none does); the
        plain arg max Q without the filter."""
        return self.rank(robot_pos, robot_speed, centres, safety_radii, velocities).action

    def rank(
        self,
        robot_pos: FloatArray,
        robot_speed: float,
        centres: FloatArray,
        safety_radii: FloatArray,
        velocities: FloatArray,
    ) -> QChoice:
        """The nine Q-values, the actions the one-frame filter vetoed, and the chosen action."""
        cfg = self.config
        q = self.policy.q_values(policy_input(cfg, robot_pos, centres, safety_radii, velocities))
        if len(centres) == 0 or not self.collision_filter:
            return QChoice(int(np.argmax(q)), q, ())
        clear = one_step_clearance(
            robot_pos, robot_speed, centres, safety_radii, velocities, cfg.delta
        )
        safe = clear >= 0.0
        vetoed = tuple(int(a) for a in np.flatnonzero(~safe))
        if not safe.any():
            return QChoice(0, q, vetoed)
        return QChoice(int(np.flatnonzero(safe)[np.argmax(q[safe])]), q, vetoed)

    def step(
        self,
        robot_pos: FloatArray,
        robot_heading: float,
        robot_speed: float,
        obstacle_centres: FloatArray,
        safety_radii: FloatArray,
        obstacle_velocities: FloatArray,
    ) -> EscapeDecision:
        m = np.asarray(robot_pos, dtype=np.float64)
        centres = np.asarray(obstacle_centres, dtype=np.float64).reshape(-1, 2)
        radii = np.asarray(safety_radii, dtype=np.float64).reshape(-1)
        vel = np.asarray(obstacle_velocities, dtype=np.float64).reshape(-1, 2)
        choice = self.rank(m, robot_speed, centres, radii, vel)
        self.last_action = choice.action
        q = tuple(round(float(v), 4) for v in choice.q)
        return action_decision(choice.action, m, robot_speed, q, choice.vetoed)


def policy_input(
    config: EscapeEnvConfig,
    robot_pos: FloatArray,
    centres: FloatArray,
    safety_radii: FloatArray,
    velocities: FloatArray,
) -> NDArray[np.float32]:
    """The paper's 16-dim observation of the escape controller's inputs, in the normalisation
    of training (``config``: D_max, v_c,max)."""
    return build_observation(robot_pos, centres, safety_radii, velocities, config.d_max,
                             config.v_c_max, config.n_nearest)  # fmt: skip


def action_decision(
    action: int,
    robot_pos: FloatArray,
    robot_speed: float,
    q: tuple[float, ...] | None = None,
    vetoed: tuple[int, ...] = (),
) -> EscapeDecision:
    """The navigator's decision for action ``action`` (0 holds; 1..8 rolls v_m along
    (a − 1)·45° in image axes), with the Q-values and vetoes it came from."""
    if action == 0:
        return EscapeDecision(None, None, True, EscapeCase.HOLD, q, vetoed)
    d = DIRECTIONS[action].copy()
    return EscapeDecision(robot_pos + robot_speed * d, d, False, EscapeCase.RL, q, vetoed)
