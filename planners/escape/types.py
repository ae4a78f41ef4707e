"""Local escape controller interface shared by the rule-based and the DQN controller.

The navigator calls :meth:`EscapeController.step` once per frame while the robot is in
escape mode; both the paper's rule-based controller (Cases I/II) and the RL controller
satisfy this Protocol.  Units: positions [px], velocities [px/frame], heading [rad].
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


class EscapeCase(StrEnum):
    """Which rule produced the decision (shown on the HUD)."""

    NONE = "none"  # no zone involved: follow the global plan
    CASE_I = "case_i"  # arrow tip in a zone: target a' = 2m − a
    CASE_II = "case_ii"  # robot centre in a zone: target c' = 2m − c_i
    RL = "rl"  # the DQN policy chose a direction
    HOLD = "hold"  # stay in place (no safe motion)


@dataclass(frozen=True, slots=True)
class EscapeDecision:
    """One frame's escape command.

    ``target``: temporary target point [px] (rule-based), or None.
    ``direction``: unit motion direction, or None (hold, or no escape needed).
    ``hold``: True when the robot should stay where it is.
    ``case``: the active :class:`EscapeCase`.
    ``q_values``: a learned controller's Q of its nine actions (stay, then 0°, 45°, …, 315°
    in image axes), for the operator to see what it weighed; None for the rule.
    ``vetoed``: the actions its collision filter ruled out this frame.
    """

    target: FloatArray | None
    direction: FloatArray | None
    hold: bool
    case: EscapeCase
    q_values: tuple[float, ...] | None = None
    vetoed: tuple[int, ...] = ()

    @property
    def active(self) -> bool:
        """True when the controller overrides the global plan this frame."""
        return self.case is not EscapeCase.NONE


class EscapeController(Protocol):
    """A per-frame local escape controller (stateful: it may hold a decision for Δ frames)."""

    def reset(self) -> None:
        """Forget any held decision (call when escape mode starts)."""

    def step(
        self,
        robot_pos: FloatArray,
        robot_heading: float,
        robot_speed: float,
        obstacle_centres: FloatArray,
        safety_radii: FloatArray,
        obstacle_velocities: FloatArray,
    ) -> EscapeDecision:
        """Decide this frame's escape motion.

        ``robot_pos`` (2,) [px]; ``robot_heading`` current motion direction [rad];
        ``robot_speed`` v_m [px/frame]; ``obstacle_centres`` (N, 2) [px]; ``safety_radii``
        (N,) r_i^sim = r_i + R + δ [px]; ``obstacle_velocities`` (N, 2) [px/frame].
        """
        ...


def unit(v: FloatArray) -> FloatArray | None:
    """``v / ‖v‖``, or None for a (near) zero vector."""
    n = float(np.hypot(v[0], v[1]))
    return None if n < 1e-12 else v / n
