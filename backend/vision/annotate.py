"""Draw what the paper's figures show on a copy of the frame (OpenCV, BGR).

Obstacles (blue box), safety zones (green circles; grid cells for discretised contours),
the robot with its heading arrow (red), the planned path and its waypoints (magenta),
targets (yellow), operator waypoints (cyan), the active controller's case label and a HUD
with fps and per-stage timings [ms].  Inputs are plain arrays so the navigator can pass its
output without importing planner types here.

This is the burned-in view of the offline tools (``parkour detect --out``, the videos of
``parkour sim --mode pipeline``).  The live stream carries :func:`raw_frame` instead: the
dashboard draws its overlay and HUD from the telemetry, so nothing covers the scene.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from backend.vision.segment import u8
from backend.vision.types import Perception, RobotState

GREEN, YELLOW, RED, BLUE = (0, 200, 0), (0, 230, 255), (0, 0, 255), (255, 120, 0)
MAGENTA, CYAN, WHITE = (255, 0, 255), (255, 255, 0), (255, 255, 255)
ORANGE, GREY = (0, 140, 255), (128, 128, 128)
FONT = cv2.FONT_HERSHEY_SIMPLEX


@dataclass(frozen=True, slots=True)
class Overlay:
    """Navigator output to draw; every point array is (K, 2) [px]."""

    path: ArrayLike | None = None
    waypoints: ArrayLike | None = None
    targets: ArrayLike | None = None
    operator_waypoints: ArrayLike | None = None
    case_label: str | None = None
    fps: float | None = None
    extra_hud: Mapping[str, str] = field(default_factory=dict)
    q_values: tuple[float, ...] | None = None  # the DQN's, while it steers
    q_vetoed: tuple[int, ...] = ()


def annotate(
    image: NDArray[np.uint8],
    perception: Perception,
    overlay: Overlay | None = None,
    max_width: int | None = None,
) -> NDArray[np.uint8]:
    """Annotated BGR copy of ``image`` (gray input is converted); the input is not modified.

    With ``max_width`` [px] a wider frame is first downscaled (INTER_LINEAR) and the overlay
    drawn at that size: drawing on the stream-sized image costs a fraction of a full frame.
    """
    s = 1.0 if max_width is None else min(1.0, max_width / image.shape[1])
    out = _base(image, s)
    ov = overlay or Overlay()
    thick = max(1, round(max(out.shape[:2]) / 900))
    _draw_obstacles(out, perception, thick, s)
    _draw_polyline(out, ov.path, MAGENTA, thick, s)
    _draw_points(out, ov.waypoints, MAGENTA, 2 * thick, thick, s)
    _draw_points(out, ov.operator_waypoints, CYAN, 5 * thick, thick, s)
    _draw_points(out, ov.targets, YELLOW, 8 * thick, thick, s)
    _draw_robot(out, perception, thick, s)
    if perception.robot.position is not None and ov.q_values is not None:
        centre = _pt(perception.robot.position, s)
        ring = max(3, round(perception.robot.radius * s))
        draw_q_compass(out, centre, ring, ov.q_values, ov.q_vetoed, thick)
    _draw_hud(out, perception, ov, thick)
    return out


def draw_q_compass(
    out: NDArray[np.uint8],
    centre: tuple[int, int],
    ring: int,
    q_values: Sequence[float],
    vetoed: Iterable[int],
    thick: int,
) -> None:
    """The DQN's nine Q-values as bars around the robot (as the dashboard draws them): stay a
    dot at ``centre``, action a = 1..8 a bar at (a − 1)·45° in image axes from ``ring`` [px]
    out, as long as its Q between the frame's lowest (short) and highest (3·``ring`` long);
    vetoed actions grey, the others yellow, the action taken (the allowed one of highest Q)
    orange and thicker."""
    q = np.asarray(q_values, dtype=np.float64)
    out_of = set(vetoed)
    allowed = [a for a in range(len(q)) if a not in out_of]
    taken = max(allowed, key=lambda a: q[a]) if allowed else -1
    span = float(q.max() - q.min())
    for a, v in enumerate(q):
        length = 0.15 + 0.85 * (v - q.min()) / span if span > 0 else 1.0
        colour = ORANGE if a == taken else GREY if a in out_of else YELLOW
        width = (3 if a == taken else 1) * thick
        if a == 0:
            cv2.circle(out, centre, max(2, round(ring * 0.5 * length)), colour, width, cv2.LINE_AA)
            continue
        d = np.array([np.cos((a - 1) * np.pi / 4), np.sin((a - 1) * np.pi / 4)])
        start = np.asarray(centre) + (ring + 2) * d
        end = start + 3.0 * ring * length * d
        cv2.line(out, _pt(start), _pt(end), colour, width, cv2.LINE_AA)


def raw_frame(image: NDArray[np.uint8], max_width: int | None = None) -> NDArray[np.uint8]:
    """The frame as the live stream carries it: a BGR copy (gray is converted), downscaled
    (INTER_LINEAR) to at most ``max_width`` [px], with nothing drawn on it."""
    return _base(image, 1.0 if max_width is None else min(1.0, max_width / image.shape[1]))


def _base(image: NDArray[np.uint8], s: float) -> NDArray[np.uint8]:
    """A BGR copy of ``image`` scaled by ``s`` ≤ 1."""
    bgr = image if image.ndim == 3 else u8(cv2.cvtColor(image, cv2.COLOR_GRAY2BGR))
    if s >= 1.0:
        return bgr.copy()
    size = (max(1, round(bgr.shape[1] * s)), max(1, round(bgr.shape[0] * s)))
    return u8(cv2.resize(bgr, size, interpolation=cv2.INTER_LINEAR))


def _pt(p: Iterable[float], s: float = 1.0) -> tuple[int, int]:
    x, y = p
    return (round(x * s), round(y * s))


def _draw_obstacles(out: NDArray[np.uint8], perc: Perception, thick: int, s: float) -> None:
    for ob in perc.obstacles:
        x, y, w, h = ob.bbox
        cv2.rectangle(out, _pt((x, y), s), _pt((x + w - 1, y + h - 1), s), BLUE, thick)
        if ob.discretised:
            for c in ob.cells:
                cv2.circle(out, _pt(c, s), round(ob.cell_radius * s), GREEN, thick, cv2.LINE_AA)
        else:
            cv2.circle(out, _pt(ob.center, s), round(ob.radius * s), GREEN, thick, cv2.LINE_AA)
        org = (round(x * s), max(10, round(y * s) - 3))
        cv2.putText(out, str(ob.id), org, FONT, 0.4 * thick, BLUE, thick, cv2.LINE_AA)


def _draw_robot(out: NDArray[np.uint8], perc: Perception, thick: int, s: float) -> None:
    r = perc.robot
    if r.position is None:
        return
    colour = RED if r.state is RobotState.TRACKING else (128, 128, 128)
    c = _pt(r.position, s)
    cv2.circle(out, c, max(3, round(r.radius * s)), colour, 2 * thick, cv2.LINE_AA)
    if r.heading is not None:
        length = max(3.0 * r.radius, 20.0)
        tip = (
            r.position[0] + length * np.cos(r.heading),
            r.position[1] + length * np.sin(r.heading),
        )
        cv2.arrowedLine(out, c, _pt(tip, s), colour, 2 * thick, cv2.LINE_AA, 0, 0.3)


def _draw_polyline(
    out: NDArray[np.uint8], pts: ArrayLike | None, colour: tuple[int, ...], thick: int, s: float
) -> None:
    arr = _points(pts) * s
    if arr.shape[0] >= 2:
        cv2.polylines(out, [np.round(arr).astype(np.int32)], False, colour, thick, cv2.LINE_AA)


def _draw_points(
    out: NDArray[np.uint8],
    pts: ArrayLike | None,
    colour: tuple[int, ...],
    radius: int,
    thick: int,
    s: float,
) -> None:
    for p in _points(pts):
        cv2.circle(out, _pt(p, s), radius, colour, thick, cv2.LINE_AA)


def _points(pts: ArrayLike | None) -> NDArray[np.float64]:
    if pts is None:
        return np.zeros((0, 2))
    return np.asarray(pts, dtype=np.float64).reshape(-1, 2)


def hud_lines(perc: Perception, ov: Overlay) -> list[str]:
    """HUD text: fps, robot state, case label, per-stage timings [ms], scale."""
    lines = []
    if ov.fps is not None:
        lines.append(f"{ov.fps:5.1f} fps")
    lines.append(f"robot: {perc.robot.state}  obstacles: {len(perc.obstacles)}")
    if ov.case_label:
        lines.append(f"controller: {ov.case_label}")
    stages = " ".join(f"{k} {v:.2f}" for k, v in perc.timings.items())
    lines.append(f"ms: {stages}")
    if perc.um_per_px is not None:
        lines.append(f"{perc.um_per_px:.4g} um/px")
    lines.extend(f"{k}: {v}" for k, v in ov.extra_hud.items())
    return lines


def _draw_hud(out: NDArray[np.uint8], perc: Perception, ov: Overlay, thick: int) -> None:
    """HUD lines in white on a darkened box in the top-left corner."""
    scale = 0.45 * thick
    step = round(18 * thick)
    lines = hud_lines(perc, ov)
    width = max(cv2.getTextSize(t, FONT, scale, thick)[0][0] for t in lines) + 12
    h = step * len(lines) + 8
    box = out[:h, :width]
    box[:] = box // 3
    for i, text in enumerate(lines):
        cv2.putText(out, text, (6, step * (i + 1)), FONT, scale, WHITE, thick, cv2.LINE_AA)
