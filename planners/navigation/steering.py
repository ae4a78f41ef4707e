"""Geometry of one navigator frame: the replanning problem and the steering point.

Replanning (paper, "Simulation Results of Local Escape Controllers": AGP replans every frame
from the current robot, obstacle and target states and the robot tracks the first waypoint).

Contained points.  A zone that contains the robot (or the target, or an operator waypoint)
would make every planner answer ``start_in_collision`` (``goal_in_collision``).  Such a zone
is *shrunk* for planning only, to ``r' = ‖p − c‖ − clamp_margin``, so the point lies just
outside it: the obstacle stays in the problem and the plan leads around it, not through it.
With an escape controller these frames are owned by the controller anyway (the robot is in
a zone); the shrink matters for controller ``none`` (AGP only, which the paper shows may
collide) and for a target covered by a passing obstacle.

Steering (Algorithm 2): the active waypoint is the first one outside the arrival circle of
radius γ around the robot; the bearing to it is θ = atan2(y_w − y_m, x_w − x_m).
"""

from __future__ import annotations

import math

import numpy as np

from planners.escape.types import unit
from planners.geometry import distances
from planners.navigation.types import NavObservation
from planners.types import BoolArray, FloatArray, Problem


def bearing(frm: FloatArray, to: FloatArray) -> float:
    """θ = atan2(Δy, Δx) [rad] from ``frm`` to ``to``."""
    d = to - frm
    return math.atan2(float(d[1]), float(d[0]))


def clamp_radii(
    points: FloatArray, centers: FloatArray, radii: FloatArray, margin: float
) -> FloatArray:
    """Safety radii shrunk so that no point in ``points`` (K, 2) lies inside any zone."""
    if len(centers) == 0 or len(points) == 0:
        return radii.copy()
    dx = points[:, None, 0] - centers[None, :, 0]
    dy = points[:, None, 1] - centers[None, :, 1]
    dist = np.sqrt(dx * dx + dy * dy).min(axis=0)  # linalg.norm's x² + y², per coordinate
    return np.minimum(radii, np.maximum(dist - margin, 0.0))


def replanning_problem(
    robot: FloatArray,
    goal: FloatArray,
    via: FloatArray,
    centers: FloatArray,
    radii: FloatArray,
    bounds: FloatArray | None,
    margin: float,
    window: float | None = None,
    slack: FloatArray | None = None,
    static: BoolArray | None = None,
) -> tuple[Problem, FloatArray]:
    """Problem robot → via… → goal with zones containing any of those points shrunk, and the
    true radii of its zones.

    Zones are planned ``slack`` (N,) [px] larger than they are (the true radii, also shrunk
    around those points, are returned for checking a kept plan).  With ``window`` [px], only
    the moving zones whose boundary lies within that distance of the robot are planned
    around (far obstacles move before the robot gets there; the plan is recomputed as they
    come near); the ``static`` ones (N,) never move, so every one is planned around, however
    far: a wall beyond the window still closes the way (a maze's corridors, Fig. S5E).
    """
    grown = radii if slack is None else radii + slack
    if window is not None and len(centers):
        near = distances(centers, robot) - grown <= window
        if static is not None:
            near |= static
        centers, radii, grown = centers[near], radii[near], grown[near]
    points = np.vstack([robot[None, :], via.reshape(-1, 2), goal[None, :]])
    clamped = clamp_radii(points, centers, grown, margin)
    problem = Problem(robot.copy(), goal.copy(), centers, clamped, bounds, via.reshape(-1, 2))
    return problem, np.minimum(radii, clamped)


def chord_slack(radii: FloatArray, gamma: float) -> FloatArray:
    """How much larger a zone of radius r [px] must be planned so that the robot's straight
    run to its steer point stays out of it while the plan follows its boundary:
    √(r² + γ²) − r.  The steer point is a waypoint about γ ahead (Algorithm 2), so the robot
    runs along a chord of the planned circle, of half-length at most γ; a chord of half-length
    γ with both ends on a circle of radius √(r² + γ²) passes the centre at r.  Without it a
    plan tangent to a wall's zones leads the arrow tip into them at every bend, and the
    escape controller pushes the robot back out: a limit cycle (the maze of Fig. S5E)."""
    return np.sqrt(radii * radii + gamma * gamma) - radii


def steer_point(waypoints: FloatArray, robot: FloatArray, gamma: float) -> FloatArray:
    """First waypoint farther than γ from the robot; the last waypoint if none is."""
    if len(waypoints) == 0:
        raise ValueError("a plan without waypoints cannot be tracked")
    d = distances(waypoints, robot)
    beyond = np.flatnonzero(d > gamma)
    return waypoints[int(beyond[0]) if len(beyond) else len(waypoints) - 1]


def first_unreached(points: FloatArray, robot: FloatArray, gamma: float) -> int:
    """Number of leading points (in visiting order) whose arrival circle holds the robot.

    Only a prefix is dropped: waypoint j + 1 counts only once waypoint j has been reached,
    and it is the caller that keeps progress between frames.
    """
    k = 0
    while k < len(points) and float(np.linalg.norm(points[k] - robot)) <= gamma:
        k += 1
    return k


def zone_triggered(obs: NavObservation, heading: float) -> bool:
    """The zone test: robot centre m or arrow tip a = m + L_a·ĥ inside a safety zone, with
    L_a = v_m + v_c,max (the paper's one-frame forecast of the robot position)."""
    if len(obs.radii) == 0:
        return False
    if float(obs.clearances().min()) < 0.0:
        return True
    speeds = np.hypot(obs.velocities[:, 0], obs.velocities[:, 1])
    reach = obs.robot_speed + float(speeds.max())
    tip = obs.robot + reach * np.array([math.cos(heading), math.sin(heading)])
    return bool((distances(obs.centers, tip) < obs.radii).any())


def away_from_deepest(obs: NavObservation) -> FloatArray | None:
    """Unit vector straight away from the deepest zone (Case II's c' = 2m − c), used when a
    controller reports no case although the zone test holds; None without zones."""
    if len(obs.radii) == 0:
        return None
    c = obs.centers[int(np.argmin(obs.clearances()))]
    return unit(obs.robot - c)
