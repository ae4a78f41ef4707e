"""Inputs and outputs of the closed-loop navigator (:mod:`planners.navigation.navigator`).

Units: positions, radii [px] in image coordinates (x right, y down); velocities and speeds
[px/frame]; headings [rad] from +x toward +y; times [ms].
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from enum import StrEnum

import numpy as np

from planners.escape.types import EscapeCase
from planners.geometry import distances
from planners.navigation.replan import ReplanPolicy
from planners.types import FloatArray, Plan


class Mode(StrEnum):
    """What the navigator is doing this frame (shown on the HUD and in telemetry)."""

    GLOBAL = "global"  # tracking the first waypoint of the current AGP plan (or a straight line)
    ESCAPE = "escape"  # inside a safety zone: the local escape controller steers
    HOLD = "hold"  # nothing is known to be safe: field off (f = 0)
    ARRIVED = "arrived"  # every target reached: field off
    IDLE = "idle"  # no target set yet: field off


def _empty2() -> FloatArray:
    return np.zeros((0, 2))


@dataclass(frozen=True, slots=True)
class NavObservation:
    """The perceived (or true, in oracle mode) state of one frame.

    ``robot`` m (2,) [px]; ``robot_velocity`` (2,) [px/frame] (measured);
    ``robot_speed`` the commanded rolling speed v_m [px/frame] (paper: L_a = v_m + v_c,max);
    ``centers`` (N, 2), ``radii`` (N,) *safety* radii r_i = r + R + δ [px], ``velocities``
    (N, 2) [px/frame]; ``bounds`` (W, H) [px] or None; ``body_radii`` (N,) contact radii
    (physical radius + R) [px] for the collision veto, None to use the safety radii;
    ``robot_radius`` R [px] keeps the robot centre ≥ R inside ``bounds`` in the veto.
    """

    robot: FloatArray
    robot_speed: float
    robot_velocity: FloatArray = field(default_factory=lambda: np.zeros(2))
    centers: FloatArray = field(default_factory=_empty2)
    radii: FloatArray = field(default_factory=lambda: np.zeros(0))
    velocities: FloatArray = field(default_factory=_empty2)
    bounds: FloatArray | None = None
    body_radii: FloatArray | None = None
    robot_radius: float = 0.0

    def __post_init__(self) -> None:
        n = self.radii.shape[0]
        if self.body_radii is not None and self.body_radii.shape != (n,):
            raise ValueError("body_radii needs one radius per centre")
        if self.centers.shape != (n, 2) or self.velocities.shape != (n, 2):
            raise ValueError("centers and velocities must be (N, 2) with one radius per centre")
        if self.robot.shape != (2,):
            raise ValueError("robot must be a 2D point")

    @classmethod
    def create(
        cls,
        robot: object,
        robot_speed: float,
        centers: object = (),
        radii: object = (),
        velocities: object | None = None,
        robot_velocity: object = (0.0, 0.0),
        bounds: object | None = None,
        body_radii: object | None = None,
        robot_radius: float = 0.0,
    ) -> NavObservation:
        """Build from array-likes (velocities default to zero: a static scene)."""
        c = np.asarray(centers, dtype=np.float64).reshape(-1, 2)
        r = np.asarray(radii, dtype=np.float64).reshape(-1)
        v = np.zeros_like(c) if velocities is None else np.asarray(velocities, np.float64)
        b = None if bounds is None else np.asarray(bounds, dtype=np.float64).reshape(2)
        return cls(
            np.asarray(robot, dtype=np.float64).reshape(2),
            float(robot_speed),
            np.asarray(robot_velocity, dtype=np.float64).reshape(2),
            c,
            r,
            v.reshape(-1, 2),
            b,
            None if body_radii is None else np.asarray(body_radii, np.float64).reshape(-1),
            float(robot_radius),
        )

    def box(self) -> tuple[FloatArray, FloatArray] | None:
        """(lo, hi) corners the robot centre can reach [px], None without bounds."""
        if self.bounds is None:
            return None
        r = np.full(2, self.robot_radius)
        return r, self.bounds - r

    @property
    def contact_radii(self) -> FloatArray:
        return self.radii if self.body_radii is None else self.body_radii

    def predicted(self, frames: int) -> NavObservation:
        """The same observation with obstacles moved ``frames`` ahead at their velocity."""
        if frames == 0 or len(self.radii) == 0:
            return self
        return replace(self, centers=self.centers + frames * self.velocities)

    def with_walls(self, depth: float = 1000.0) -> NavObservation:
        """Add the image border as four static "mirror" zones for the local controllers.

        The zone of the left wall is centred at (−depth, y_m) with radius depth + b, where
        b = R + (the widest safety margin of any zone, r_i − body_i), so the robot is inside
        it exactly when x_m < b, and Case II's c' = 2m − c points straight off the wall.
        """
        if self.bounds is None:
            return self
        margin = float((self.radii - self.contact_radii).max()) if len(self.radii) else 0.0
        b = self.robot_radius + margin
        (x, y), (w, h) = self.robot, self.bounds
        walls = np.array([[-depth, y], [w + depth, y], [x, -depth], [x, h + depth]])
        return replace(
            self,
            centers=np.vstack([self.centers, walls]),
            radii=np.concatenate([self.radii, np.full(4, depth + b)]),
            velocities=np.vstack([self.velocities, np.zeros((4, 2))]),
            body_radii=np.concatenate([self.contact_radii, np.full(4, depth + self.robot_radius)]),
        )

    def clearances(self) -> FloatArray:
        """Signed clearance φ_i = ‖m − c_i‖ − r_i of the robot centre to every zone [px]."""
        return distances(self.centers, self.robot) - self.radii


@dataclass(frozen=True, slots=True)
class NavConfig:
    """Navigator settings.

    ``arrival_radius`` γ [px] (Algorithm 2); ``use_global`` False is the local-only mode
    (straight line toward the target, plus the escape controller if any: paper Fig. S10);
    ``loop_targets`` restarts at the first target after the last; ``handback_frames`` keeps
    the escape controller in charge for that many frames after the robot has left every
    zone (hysteresis, 0 = the paper's immediate hand-back); ``clamp_margin`` [px] is how far
    inside a shrunk zone's boundary a contained point ends up (see ``navigator`` docs);
    ``predict_frames`` k ≥ 0 shows the escape controller (and the zone test) the obstacles
    where they will be k frames ahead, c_i + k·v_i (0 = the paper's current positions);
    ``wall_zones`` shows the local controllers the image border as zones
    (:meth:`NavObservation.with_walls`; the border stops the robot, so reflecting into it is
    no escape); ``replan`` is the replanning policy (:mod:`planners.navigation.replan`);
    ``safety_filter`` turns on the collision veto of :mod:`planners.navigation.veto` (forecast
    ``filter_horizon`` frames; not in the paper, off reproduces the paper's controllers exactly);
    ``plan_window`` [px] plans only around zones within that distance of the robot (None:
    every zone, as in the paper); ``frame_budget_ms`` [ms of thread CPU time] bounds one
    step: a planner with ``plan_until`` is stopped at the deadline (TIMEOUT), any other plan
    that arrives after it is kept for the next frame but not acted on (HOLD this frame, event
    ``over_budget``; None: no budget, as in the paper); ``infeasibility_test`` runs the exact
    separation test (:mod:`planners.separation`) before each fresh plan, so a
    blocked lumen is answered INFEASIBLE in about a millisecond instead of an exhaustive search.
    """

    arrival_radius: float = 20.0
    use_global: bool = True
    loop_targets: bool = False
    handback_frames: int = 0
    clamp_margin: float = 1e-3
    predict_frames: int = 0
    wall_zones: bool = True
    safety_filter: bool = True
    plan_window: float | None = None
    filter_horizon: int = 10
    replan: ReplanPolicy = field(default_factory=ReplanPolicy)
    frame_budget_ms: float | None = None
    infeasibility_test: bool = True


@dataclass(frozen=True, slots=True)
class NavDecision:
    """The navigator's output for one frame.

    ``heading`` θ [rad] to roll toward, or None when the field must be off (HOLD, ARRIVED,
    IDLE).  ``steer_point`` is the point steered at (first waypoint beyond γ, the escape
    target, or the target itself).  ``plan`` is this frame's global plan (None in local-only
    mode or while escaping without a plan).  ``case`` is the escape controller's
    :class:`~planners.escape.types.EscapeCase` (None while the global plan steers).
    ``events`` are (kind, message) pairs.  ``plan_ms``/``escape_ms`` are wall times [ms];
    ``cpu_ms`` is the thread CPU time of the whole step [ms] (unaffected by other processes
    competing for the cores).
    ``over_budget`` marks a frame whose plan arrived after ``NavConfig.frame_budget_ms``.
    ``q_values``/``q_vetoed``: a learned escape controller's nine Q-values and the actions
    its filter vetoed (:class:`~planners.escape.types.EscapeDecision`), while it steers.
    """

    mode: Mode
    heading: float | None
    steer_point: FloatArray | None = None
    target: FloatArray | None = None
    target_index: int = 0
    plan: Plan | None = None
    case: EscapeCase | None = None
    distance: float = float("nan")
    plan_ms: float = 0.0
    escape_ms: float = 0.0
    events: tuple[tuple[str, str], ...] = ()
    vetoed: bool = False
    cpu_ms: float = 0.0
    over_budget: bool = False
    q_values: tuple[float, ...] | None = None
    q_vetoed: tuple[int, ...] = ()

    @property
    def holding(self) -> bool:
        return self.heading is None
