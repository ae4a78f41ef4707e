"""Drawing of the escape env (Movie S4(ii), the DQN training environment of paper Fig. 5A).

One pure function turns an env state into an RGB image: obstacles (static ones darker), their
safety zones r_i^sim = r_i + R + δ as thin rings (the zone the robot is in is filled lightly),
the microrobot and its heading.  Lengths are in arena pixels [px]; the image is scaled to
``size`` [px] on its longer side.
"""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray

from hardware.sim.disks import Disks

BACKGROUND = (246, 246, 240)
OBSTACLE = (150, 150, 150)
STATIC_OBSTACLE = (80, 80, 80)
ZONE = (230, 140, 40)
ZONE_INSIDE = (250, 215, 170)
ROBOT = (200, 30, 30)


def draw_escape(
    robot: NDArray[np.float64],
    heading: NDArray[np.float64],
    disks: Disks,
    zone_radii: NDArray[np.float64],
    robot_radius: float,
    bounds: tuple[float, float],
    size: int = 512,
) -> NDArray[np.uint8]:
    """The state as an RGB ``uint8`` image of shape (h, w, 3), w/h = bounds' aspect ratio."""
    scale = size / max(bounds)
    w, h = max(1, round(bounds[0] * scale)), max(1, round(bounds[1] * scale))
    image = np.full((h, w, 3), BACKGROUND, np.uint8)

    def px(p: NDArray[np.float64]) -> tuple[int, int]:
        return round(float(p[0]) * scale), round(float(p[1]) * scale)

    inside = np.hypot(*(disks.pos - robot).T) < zone_radii if disks.n else np.zeros(0, bool)
    for j in np.flatnonzero(inside):
        cv2.circle(image, px(disks.pos[j]), round(zone_radii[j] * scale), ZONE_INSIDE, -1)
    for i in range(disks.n):
        centre = px(disks.pos[i])
        cv2.circle(image, centre, round(zone_radii[i] * scale), ZONE, 1, cv2.LINE_AA)
        colour = STATIC_OBSTACLE if disks.static[i] else OBSTACLE
        cv2.circle(image, centre, max(1, round(disks.radius[i] * scale)), colour, -1, cv2.LINE_AA)
    tip = robot + heading * (3.0 * robot_radius)
    cv2.arrowedLine(image, px(robot), px(tip), ROBOT, 2, cv2.LINE_AA, tipLength=0.3)
    cv2.circle(image, px(robot), max(2, round(robot_radius * scale)), ROBOT, -1, cv2.LINE_AA)
    return image
