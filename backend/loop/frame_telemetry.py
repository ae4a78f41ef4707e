"""The :class:`~backend.telemetry.FrameTelemetry` of one pipeline frame."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from backend.telemetry import (
    RL_ACTIONS,
    CoilTelemetry,
    FrameTelemetry,
    ObstacleTelemetry,
    PolicyTelemetry,
    RobotTelemetry,
    SelectionTelemetry,
    ZoneTelemetry,
)
from backend.vision.types import Perception
from hardware.protocols import FieldCommand
from planners.escape.types import EscapeCase
from planners.navigation.types import Mode, NavDecision


def _xy(p: NDArray[np.float64] | None) -> tuple[float, float] | None:
    if p is None:
        return None
    return (round(float(p[0]), 2), round(float(p[1]), 2))


def telemetry(
    perc: Perception,
    decision: NavDecision | None,
    command: FieldCommand,
    stage_ms: dict[str, float],
    fps: float,
    selection: SelectionTelemetry | None = None,
) -> FrameTelemetry:
    """The frame's report; ``fps`` is the camera frame rate [Hz] that turns the robot's speed
    [px/frame] into [µm/s] (None while the scale is unknown).  Obstacles carry their physical
    radius ½·d [px]; ``selection`` is the outcome of a robot click processed on this frame."""
    r = perc.robot
    x, y = r.position if r.position is not None else (None, None)
    vx, vy = r.velocity
    speed_px = float(r.window_speed)
    um = perc.um_per_px
    d = decision
    return FrameTelemetry(
        robot_state=r.state,
        robot=RobotTelemetry(x=x, y=y, vx=vx, vy=vy),
        speed_px_frame=round(speed_px, 3),
        speed_um_s=None if um is None else round(speed_px * um * fps, 2),
        mode=Mode.IDLE if d is None else d.mode,
        case=None if d is None else d.case,
        target=None if d is None else _xy(d.target),
        target_index=None if d is None else d.target_index,
        distance=None if d is None or math.isnan(d.distance) else round(d.distance, 2),
        steer_point=None if d is None else _xy(d.steer_point),
        plan_status=None if d is None or d.plan is None else d.plan.status,
        vetoed=False if d is None else d.vetoed,
        command="off" if command.is_off else CoilTelemetry(
            alpha=round(command.alpha, 5), beta=round(command.beta, 5),
            frequency=command.frequency, amplitude=command.amplitude),
        n_obstacles=len(perc.obstacles),
        obstacles=tuple(
            ObstacleTelemetry(
                id=o.id,
                center=(round(o.center[0], 2), round(o.center[1], 2)),
                radius=round(0.5 * o.diameter, 2),
            )
            for o in perc.obstacles
        ),
        stage_ms={k: round(v, 4) for k, v in stage_ms.items()},
        path=plan_path(d),
        escape_zone=escape_zone(perc, d),
        selection=selection,
        policy=policy(d),
    )  # fmt: skip


def policy(decision: NavDecision | None) -> PolicyTelemetry | None:
    """The DQN's Q-values and its filter's verdicts on a frame it steered, else None."""
    if decision is None or decision.q_values is None:
        return None
    vetoed = set(decision.q_vetoed)
    allowed = tuple(a not in vetoed for a in range(RL_ACTIONS))
    return PolicyTelemetry(q=decision.q_values, allowed=allowed)


PATH_TOLERANCE = 0.5  # [px]: how far the drawn path may stray from the plan's polyline


def plan_path(decision: NavDecision | None) -> tuple[tuple[float, float], ...]:
    """This frame's AGP plan [px] (robot → target) to draw, empty without a valid one: its
    polyline simplified to within :data:`PATH_TOLERANCE` (the strip's many collinear
    vertices dropped; :func:`simplify`), at 0.1 px."""
    plan = None if decision is None else decision.plan
    if plan is None or not plan.ok or decision is None:
        return ()
    if decision.mode in (Mode.ARRIVED, Mode.IDLE) or len(plan.waypoints) == 0:
        return ()
    pts = np.asarray(plan.waypoints, dtype=np.float64).reshape(-1, 2)
    kept = np.round(pts[simplify(pts, PATH_TOLERANCE)], 1).tolist()
    return tuple((x, y) for x, y in kept)


def simplify(pts: NDArray[np.float64], tol: float) -> NDArray[np.intp]:
    """Indices of the vertices Ramer–Douglas–Peucker keeps (distances to the segment, not its
    line): every dropped vertex lies within ``tol`` [px] of the kept polyline; the ends are
    always kept."""
    n = len(pts)
    keep = np.zeros(n, dtype=bool)
    keep[[0, n - 1]] = True
    stack = [(0, n - 1)]
    while stack:
        i, j = stack.pop()
        if j - i < 2:
            continue
        a, d = pts[i], pts[j] - pts[i]
        rel = pts[i + 1 : j] - a
        t = np.clip(rel @ d / max(float(d @ d), 1e-12), 0.0, 1.0)  # nearest on the segment
        off = np.hypot(*(rel - t[:, None] * d).T)
        k = int(np.argmax(off))
        if off[k] > tol:
            keep[i + 1 + k] = True
            stack += [(i, i + 1 + k), (i + 1 + k, j)]
    return np.flatnonzero(keep)


def escape_zone(perc: Perception, decision: NavDecision | None) -> ZoneTelemetry | None:
    """The safety zone that triggered this frame's escape case, recovered from the case's
    temporary target (rule-based controller, paper "Local Escape Controller"): Case I aims at
    a' = 2m − a, so the arrow tip a = 2m − a' lies in the zone; Case II aims at c' = 2m − c_i,
    so the zone's centre is c_i = 2m − c'.  Without a target (the DQN, HOLD) it is the zone
    with the least clearance to m.  None outside escape, or when the image border triggered."""
    r = perc.robot
    if decision is None or decision.case in (None, EscapeCase.NONE) or r.position is None:
        return None
    ids, centres, radii = _zones(perc)
    if len(ids) == 0:
        return None
    m = np.asarray(r.position, dtype=np.float64)
    point, case, aim = m, decision.case, decision.steer_point
    if case in (EscapeCase.CASE_I, EscapeCase.CASE_II) and aim is not None:
        point = 2.0 * m - np.asarray(aim, dtype=np.float64)
    dist = np.linalg.norm(centres - point, axis=1)
    k = int(np.argmin(dist if case is EscapeCase.CASE_II else dist - radii))
    if dist[k] - radii[k] > r.radius:  # no zone there: the image border (or one since gone)
        return None
    c = centres[k]
    return ZoneTelemetry(
        center=(round(float(c[0]), 2), round(float(c[1]), 2)),
        radius=round(float(radii[k]), 2),
        obstacle_id=int(ids[k]),
    )


def _zones(perc: Perception) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]:
    """Every safety zone as the navigator sees it: obstacle ids (K,), centres (K, 2) [px] and
    safety radii (K,) [px]; a discretised contour gives one zone per grid cell."""
    round_ = [ob for ob in perc.obstacles if not ob.discretised]
    ids = [np.array([ob.id for ob in round_], dtype=np.int64)]
    centres = [np.array([ob.center for ob in round_], dtype=np.float64).reshape(-1, 2)]
    radii = [np.array([ob.radius for ob in round_], dtype=np.float64)]
    for ob in perc.obstacles:
        if ob.discretised:
            ids.append(np.full(len(ob.cells), ob.id, dtype=np.int64))
            centres.append(ob.cells)
            radii.append(np.full(len(ob.cells), ob.cell_radius))
    return np.concatenate(ids), np.concatenate(centres), np.concatenate(radii)
