"""The 200-frame synthetic video: cells cross each other and the robot, one enters at an
edge and one leaves at another."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from backend.vision.synthetic import Ellipse, Scene, Truth, Wall

FRAMES = 200
ROBOT = Ellipse((60.0, 240.0), (12.0, 12.0), 0.0, (2.0, 0.3))
CELLS = (
    Ellipse((160.0, 405.0), (14.0, 11.0), 30.0, (0.0, -2.5)),  # crosses the robot ~t=60
    Ellipse((350.0, 150.0), (13.0, 13.0), 0.0, (1.5, 1.5)),  # B and C cross ~t=67
    Ellipse((550.0, 150.0), (15.0, 10.0), 60.0, (-1.5, 1.5)),
    Ellipse((620.0, 300.0), (13.0, 11.0), 0.0, (-2.2, 0.0)),  # crosses the robot ~t=133
    Ellipse((-15.0, 400.0), (12.0, 12.0), 0.0, (2.0, -0.5)),  # born at the left edge
    Ellipse((500.0, 400.0), (16.0, 13.0), 45.0, (0.0, 0.0)),  # static
    Ellipse((80.0, 150.0), (11.0, 9.0), 10.0, (0.8, 0.4)),
)


def video_scene(halo: bool = True) -> Scene:
    """With ``halo=False`` touching objects merge into one blob instead of being separated
    by a bright phase ring."""
    wall = Wall(y0=40.0, amp=15.0, period=450.0, thickness=24)
    return Scene(640, 480, CELLS, ROBOT, wall, noise=4.0, blur=1.0, seed=11, halo=halo)


def isolated(truth: Truth, shape: tuple[int, int], margin: float = 6.0) -> NDArray[np.bool_]:
    """(N,) cells fully inside the frame and clear of every other cell and the robot."""
    h, w = shape
    c, ext = truth.centers, truth.half_extents
    rad = ext.max(axis=1) + 2.0  # with the halo
    inside = (c[:, 0] - ext[:, 0] > 2) & (c[:, 0] + ext[:, 0] < w - 3)
    inside &= (c[:, 1] - ext[:, 1] > 2) & (c[:, 1] + ext[:, 1] < h - 3)
    d = np.hypot(*(c[:, None, :] - c[None, :, :]).transpose(2, 0, 1))
    np.fill_diagonal(d, np.inf)
    clear = (d > rad[:, None] + rad[None, :] + margin).all(axis=1)
    assert truth.robot is not None and truth.wall_mask is not None
    dr = np.hypot(c[:, 0] - truth.robot[0], c[:, 1] - truth.robot[1])
    wall_rows = np.flatnonzero(truth.wall_mask.any(axis=1))
    off_wall = c[:, 1] - rad > wall_rows.max() + margin
    keep: NDArray[np.bool_] = inside & clear & off_wall & (dr > rad + ROBOT.axes[0] + 3 + margin)
    return keep
