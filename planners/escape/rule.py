"""The paper's rule-based local escape controller ("Rule-based Local Escape Controller").

With robot centre m, heading ĥ and arrow tip ``a = m + L_a·ĥ`` where ``L_a = v_m + v_c,max``
(one-frame look-ahead; v_c,max = fastest observed obstacle speed):

* **Case II** – m lies in a safety zone: temporary target ``c' = 2m − c_i`` for the nearest
  such obstacle i (its centre reflected through m, i.e. straight away from it).
* **Case I** – otherwise, if a lies in a zone: temporary target ``a' = 2m − a`` (reverse).

Case II is checked first because the robot is already inside a zone (documented choice; the
paper lists the cases without a precedence).  The chosen target is held for Δ frames
(``hold_frames``), then the cases are re-evaluated.  Pure numpy, no I/O.
"""

from __future__ import annotations

import numpy as np

from planners.escape.types import EscapeCase, EscapeDecision, FloatArray, unit

_FOLLOW = EscapeDecision(None, None, False, EscapeCase.NONE)


def arrow_tip(robot_pos: FloatArray, heading: float, length: float) -> FloatArray:
    """a = m + L_a·ĥ [px]."""
    return robot_pos + length * np.array([np.cos(heading), np.sin(heading)])


def inside(point: FloatArray, centres: FloatArray, radii: FloatArray) -> np.ndarray:
    """Mask of zones (centres (N, 2), radii (N,)) strictly containing ``point``."""
    d = centres - point
    return np.einsum("ij,ij->i", d, d) < radii * radii


def classify(
    robot_pos: FloatArray,
    heading: float,
    lookahead: float,
    centres: FloatArray,
    radii: FloatArray,
) -> tuple[EscapeCase, FloatArray | None]:
    """The active case and its temporary target (None for NONE)."""
    m = np.asarray(robot_pos, dtype=np.float64)
    if len(centres) == 0:
        return EscapeCase.NONE, None
    in_m = inside(m, centres, radii)
    if in_m.any():
        idx = np.flatnonzero(in_m)
        d = np.linalg.norm(centres[idx] - m, axis=1) - radii[idx]
        c = centres[idx[int(np.argmin(d))]]
        return EscapeCase.CASE_II, 2.0 * m - c
    a = arrow_tip(m, heading, lookahead)
    if inside(a, centres, radii).any():
        return EscapeCase.CASE_I, 2.0 * m - a
    return EscapeCase.NONE, None


class RuleEscapeController:
    """Cases I/II with a Δ-frame hold; satisfies :class:`planners.escape.types.EscapeController`.

    ``hold_frames`` is Δ ∈ ℕ (≥ 1; 1 re-evaluates every frame).  The decision's
    ``direction`` is the unit vector from m to the target at decision time, kept while held.
    """

    def __init__(self, hold_frames: int = 3) -> None:
        if hold_frames < 1:
            raise ValueError("hold_frames must be >= 1")
        self.hold_frames = hold_frames
        self._held: EscapeDecision | None = None
        self._left = 0

    @property
    def case(self) -> EscapeCase:
        """The currently active case (for the HUD)."""
        return self._held.case if self._held is not None and self._left > 0 else EscapeCase.NONE

    def reset(self) -> None:
        self._held, self._left = None, 0

    def step(
        self,
        robot_pos: FloatArray,
        robot_heading: float,
        robot_speed: float,
        obstacle_centres: FloatArray,
        safety_radii: FloatArray,
        obstacle_velocities: FloatArray,
    ) -> EscapeDecision:
        if self._held is not None and self._left > 0:
            self._left -= 1
            return self._held
        centres = np.asarray(obstacle_centres, dtype=np.float64).reshape(-1, 2)
        radii = np.asarray(safety_radii, dtype=np.float64).reshape(-1)
        vel = np.asarray(obstacle_velocities, dtype=np.float64).reshape(-1, 2)
        v_c_max = float(np.max(np.linalg.norm(vel, axis=1))) if len(vel) else 0.0
        m = np.asarray(robot_pos, dtype=np.float64)
        case, target = classify(m, robot_heading, robot_speed + v_c_max, centres, radii)
        if target is None:
            self.reset()
            return _FOLLOW
        direction = unit(target - m)
        decision = EscapeDecision(target, direction, direction is None, case)
        self._held, self._left = decision, self.hold_frames - 1
        return decision
