"""Oracle-mode video frames: the simulated microscope image with the navigator's overlay
(plan magenta, steering point red, targets yellow, mode and escape case as text, and the
DQN's Q-values round the robot while it steers)."""

from __future__ import annotations

import cv2
import numpy as np

from backend.vision.annotate import draw_q_compass
from hardware.sim.render import RenderConfig, Renderer
from hardware.sim.scenes import Scene
from hardware.sim.world import WorldSnapshot
from planners.navigation.types import NavDecision

_RENDERERS: dict[int, Renderer] = {}


def draw_oracle(scene: Scene, snap: WorldSnapshot, decision: NavDecision) -> np.ndarray:
    """BGR frame of ``snap`` (with the scene's cell looks) with ``decision`` drawn on it."""
    world = scene.world
    renderer = _RENDERERS.get(id(world))
    if renderer is None:
        _RENDERERS.clear()
        config = RenderConfig(perturb=scene.camera(RenderConfig().perturb))
        renderer = _RENDERERS[id(world)] = Renderer.for_world(world, config)
    img = renderer.render(snap)
    thick = max(1, round(max(img.shape[:2]) / 700))
    if decision.plan is not None and len(decision.plan.waypoints) > 1:
        pts = np.round(decision.plan.waypoints).astype(np.int32).reshape(-1, 1, 2)
        cv2.polylines(img, [pts], False, (255, 0, 255), thick)
    if decision.steer_point is not None:
        x, y = np.round(decision.steer_point).astype(int)
        cv2.circle(img, (int(x), int(y)), 4 * thick, (0, 0, 255), -1)
    for x, y in np.round(snap.targets).astype(int):
        cv2.circle(img, (int(x), int(y)), 8 * thick, (0, 230, 255), thick)
    if decision.q_values is not None:
        x, y = np.round(snap.robot_pos).astype(int)
        ring = max(3, round(snap.robot_radius))
        draw_q_compass(img, (int(x), int(y)), ring, decision.q_values, decision.q_vetoed, thick)
    label = f"frame {snap.frame}  {decision.mode}" + (f"  {decision.case}" if decision.case else "")
    cv2.putText(
        img, label, (10, 30 * thick), cv2.FONT_HERSHEY_SIMPLEX, 0.8 * thick, (0, 0, 255), thick
    )
    return img
