"""Shared synthetic scenes with known truth for the vision tests."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.typing import NDArray

from backend.vision.synthetic import Ellipse, Renderer, Scene, Truth, Wall


def still_scene(seed: int = 3) -> Scene:
    """Disks and ellipses (no overlap), a curved wall on top, a Janus robot."""
    cells = (
        Ellipse((100.3, 200.7), (15.0, 15.0)),
        Ellipse((220.6, 330.2), (20.0, 12.0), 30.0),
        Ellipse((400.1, 250.9), (12.0, 8.0), 100.0),
        Ellipse((520.5, 400.4), (25.0, 25.0)),
        Ellipse((300.0, 150.0), (18.0, 10.0), 0.0),
        Ellipse((560.2, 180.8), (11.0, 11.0)),
    )
    robot = Ellipse((420.4, 380.6), (12.0, 12.0), 0.0, (1.0, 0.0))
    wall = Wall(y0=40.0, amp=18.0, period=500.0, thickness=26)
    return Scene(640, 480, cells, robot, wall, noise=4.0, blur=1.0, seed=seed)


@pytest.fixture
def still() -> tuple[Scene, NDArray[np.uint8], Truth]:
    scene = still_scene()
    image, truth = Renderer(scene).frame(0)
    return scene, image, truth


#: skimage.data.coins(), "Greek coins from Pompeii" (303 × 384 px, gray): 24 coins.
COINS = 24


def coins() -> NDArray[np.uint8]:
    """A real photograph with a known object count, shipped with scikit-image."""
    from skimage import data

    return np.asarray(data.coins(), np.uint8)  # type: ignore[no-untyped-call]
