"""The hand-off between AGP and the local escape controller (navigator step 2–3).

The controller takes over while the zone test holds for the robot centre m or the arrow tip
a = m + L_a·ĥ (:func:`planners.navigation.steering.zone_triggered`), on the current or the
``predict_frames``-ahead obstacles, with the image border as zones when ``wall_zones``; it
keeps control ``handback_frames`` frames longer while it still reports an active case.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planners.escape.types import EscapeController, EscapeDecision
from planners.navigation.steering import away_from_deepest, bearing, zone_triggered
from planners.navigation.types import NavConfig, NavObservation
from planners.types import FloatArray


def motion_heading(last: float | None, obs: NavObservation, target: FloatArray) -> float:
    """ĥ for the arrow tip: the last commanded rolling direction (what the robot does next
    frame), else the measured velocity, else the target bearing."""
    if last is not None:
        return last
    v = obs.robot_velocity
    if float(np.hypot(v[0], v[1])) > 1e-9:
        return float(np.arctan2(v[1], v[0]))
    return bearing(obs.robot, target)


@dataclass(frozen=True, slots=True)
class EscapeQuery:
    """What the escape controller is shown in a frame it steers: ``ahead``, the observation
    (with the border zones when ``wall_zones``) ``predict_frames`` ahead, whose robot, speed,
    centres, safety radii and velocities it receives; ``heading`` ĥ [rad]; ``handback`` the
    hand-back frames left after this frame; ``triggered`` whether the zone test holds now (a
    controller that reports no case keeps control only then)."""

    ahead: NavObservation
    heading: float
    handback: int
    triggered: bool


def escape_query(
    obs: NavObservation, heading: float, config: NavConfig, escaping: bool, handback: int
) -> EscapeQuery | None:
    """The controller's inputs when it is asked this frame, else None (AGP steers).  Pure."""
    if config.wall_zones:
        obs = obs.with_walls()
    ahead = obs.predicted(config.predict_frames)
    now = zone_triggered(obs, heading)
    if now or zone_triggered(ahead, heading):
        handback = config.handback_frames
    elif escaping and handback > 0:
        handback -= 1
    else:
        return None
    return EscapeQuery(ahead, heading, handback, now)


def escape_decision(
    escape: EscapeController,
    obs: NavObservation,
    heading: float,
    config: NavConfig,
    escaping: bool,
    handback: int,
) -> tuple[EscapeDecision | None, int]:
    """The controller's decision when it steers this frame, else None (AGP steers), and the
    hand-back frames left."""
    query = escape_query(obs, heading, config, escaping, handback)
    if query is None:
        return None, handback
    a = query.ahead
    decision = escape.step(a.robot, heading, a.robot_speed, a.centers, a.radii, a.velocities)
    if not decision.active and not query.triggered:
        return None, query.handback
    return decision, query.handback


def escape_motion(
    obs: NavObservation, decision: EscapeDecision
) -> tuple[float | None, FloatArray | None]:
    """(heading θ or None for HOLD, the point steered at) of an escape decision; in a zone
    with no case of its own the robot backs away from the deepest zone."""
    direction = None if decision.hold else decision.direction
    if direction is None and not decision.active:
        direction = away_from_deepest(obs)
    heading = None if direction is None else float(np.arctan2(direction[1], direction[0]))
    point = decision.target
    if point is None and direction is not None:
        point = obs.robot + obs.robot_speed * direction
    return heading, point
